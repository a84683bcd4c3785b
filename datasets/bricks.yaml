# The recipe of the brick dataset (paper IV-A: 6030 images, 78/20/2 split, Fig. 13).
# Every randomisation range lives here, so one file and a seed reproduce a dataset:
#   shiplift dataset generate --recipe datasets/bricks.yaml --out data/bricks
# [lo, hi] pairs are uniform ranges; {name: weight} maps are categorical choices.
# Command-line options (--n, --split, --seed, --imgsz) override the `dataset` section.

dataset:
  n: 6030
  split: [0.78, 0.20, 0.02]      # train, val, test
  seed: 0
  imgsz: 640                      # image width [px]; the camera model is rescaled to it
  image_format: jpg               # jpg or png for the colour images
  jpeg_quality: 95                # of the stored file (the artefacts below come on top)

camera:
  calib: null                     # ROS camera_info YAML; null = shipped RealSense L515 640x480
  height_m: [0.3, 1.2]            # optical centre above the floor
  tilt_deg: [30, 70]              # optical axis below the horizon
  roll_deg_std: 2.0

bricks:                           # LEGO Duplo 2x4, the three classes
  count: [1, 8]
  colors: [red, green, blue]      # class ids 0, 1, 2 in this order
  tint_std: 0.07                  # per-channel log-normal jitter of the plastic's albedo
  brightness: [0.8, 1.15]
  specular: [0.05, 0.3]           # Blinn-Phong lobe of the glossy ABS
  shininess: [40, 200]
  hollow_stud_prob: 0.0           # tube studs (a ring seen from above) as on real Duplo; 0 keeps
                                  # the paper's closed studs
  max_distance_m: 2.0             # farthest brick centre from the camera, along the floor
  border_margin: 0.08             # centres may fall this fraction of the size beyond the border
  touch_prob: 0.3                 # a brick is put against an earlier one, aligned or crossed
  gap_m: [0.0, 0.002]
  stack_prob: 0.0                 # a brick is put on an earlier one's studs, aligned or crossed
  on_end_prob: 0.0                # a brick stands on a short end, studs sideways
  upside_down_prob: 0.0           # a brick lies on its studs (0, 0, 0: every brick upright on
                                  # the floor, the paper's scenes)

distractors:                      # anything that is not a 2x4 brick of the three colours
  count: [0, 5]
  shapes: {duplo_2x2: 0.4, cylinder: 0.3, box: 0.3, duplo_2x3: 0, duplo_1x4: 0, duplo_2x4: 0}
  colors: [yellow, orange, white, black, grey, purple, brown, pink, tan]
  class_color_prob: 0.0           # a distractor that cannot be the load (not a 2x4) takes a
                                  # class colour: red/green/blue 2x2 Duplo, jars, boxes
  hollow_stud_prob: 0.0           # the Duplo distractors' studs, as bricks.hollow_stud_prob
  near_brick_prob: 0.5            # put between the camera and a brick, to occlude it partly
  touch_prob: 0.0                 # put against a brick or another distractor, aligned or
                                  # crossed, bricks.gap_m apart: packed Duplo on a table
  stack_prob: 0.0                 # a Duplo distractor on an upright Duplo (a load or not)
  on_end_prob: 0.0                # the Duplo distractors' poses, as the bricks' keys
  upside_down_prob: 0.0
  cylinder_radius_m: [0.01, 0.04]
  cylinder_height_m: [0.02, 0.12]
  box_size_m: [0.02, 0.15]
  specular: [0.02, 0.4]
  shininess: [5, 80]

ground:
  textures: {noise: 0.2, wood: 0.25, concrete: 0.25, checker: 0.15, color: 0.15, photo: 0}
  extent_m: [0.6, 2.4]            # one texture tile's side; the floor repeats it
  photos: [skimage]               # kind photo: folders of real photos, or skimage (the photos
                                  # that ship in scikit-image's data module)
  photo_px: 512                   # texels along a photo tile's side
  photo_extent_per_height: [1.0, 4.0]   # a photo tile's side over the camera's height
  texture_px: 256                 # texels along a tile's side (a power of two; half for the
                                  # smooth kinds noise and color)
  specular: [0.0, 0.15]
  shininess: [5, 40]

light:                            # one directional light plus ambient
  elevation_deg: [20, 85]
  color_temperature_k: [2700, 7500]
  intensity: [1.5, 3.5]
  ambient: [0.12, 0.55]           # ambient relative to the direct light
  shadow_softness_px: [0.5, 2.0]

color_sensor:
  exposure_ev: [-0.8, 0.6]        # around auto exposure (mean luminance 0.18)
  white_balance_std: 0.06         # per-channel log gain
  read_noise: [0.002, 0.012]      # std in linear units
  shot_noise: [0.0005, 0.004]     # variance per unit of linear signal
  blur_prob: 0.5
  blur_sigma_px: [0.3, 1.3]
  motion_blur_prob: 0.1
  motion_blur_px: [2, 7]
  jpeg_prob: 0.5
  jpeg_quality: [35, 95]

depth_sensor:                     # RealSense-like aligned depth, uint16 mm, 0 = invalid
  min_range_m: 0.25
  max_range_m: 9.0
  noise_mm: [0.5, 1.5]            # sigma = a + b z^2: a [mm]
  noise_mm_per_m2: [0.5, 2.5]     #                    b [mm/m^2]
  edge_threshold_m: 0.015         # a depth step above this (and 3 % of z) is an edge
  edge_dropout_prob: [0.3, 0.9]
  dark_threshold: 0.02            # linear albedo (luminance) below which returns fail
  dark_dropout_prob: 0.7
  grazing_deg: 78                 # angle between ray and normal beyond which returns fail
  grazing_dropout_prob: 0.8
  random_dropout: [0.0, 0.01]

labels:
  # Bricks whose visible fraction (visible pixels / pixels it would cover unoccluded and
  # uncropped) is below this, or with fewer visible pixels than min_pixels, are kept in the
  # COCO file with iscrowd = 1 (pycocotools then ignores detections on them: neither a hit nor
  # a miss) and left out of the YOLO txt; the meta JSON lists them with "ignore": true.
  min_visible_fraction: 0.25
  min_pixels: 30
