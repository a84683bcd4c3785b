# The wrist recipe: a camera on the gripper, 10-25 cm over a table, looking (nearly) straight
# down, as eye-in-hand pick-and-place setups mount it (issue 26). A brick then spans a quarter to
# two thirds of the frame, and the Duplo that is not the load (2x2 in the class colours above all)
# lies beside it and against it, so size and stud count, not colour, tell the load apart.
#   shiplift dataset generate --recipe datasets/bricks_wrist.yaml --out data/wrist \
#       --backgrounds ../shared/real/desk_negatives/images
# Only the keys that change are given; the rest comes from bricks.yaml (the paper's view).

camera:
  height_m: [0.10, 0.25]          # optical centre over the table
  tilt_deg: [75, 90]              # 90: straight down
  roll_deg_std: 30.0              # a wrist turns with the gripper

bricks:
  count: [0, 3]                   # an image without the load now and then: hard negatives
  touch_prob: 0.5
  border_margin: 0.0              # centres inside the image
  hollow_stud_prob: 0.7           # real Duplo studs are tubes

distractors:
  count: [1, 6]
  shapes: {duplo_2x2: 0.6, duplo_2x3: 0.1, duplo_1x4: 0.1, duplo_2x4: 0.1, cylinder: 0.05,
           box: 0.05}
  class_color_prob: 0.65          # most of them red, green or blue: only the 2x4 is the load
  hollow_stud_prob: 0.7
  near_brick_prob: 0.3
  touch_prob: 0.6                 # packed: 2x2s against the load and each other
  box_size_m: [0.02, 0.08]

ground:
  textures: {noise: 0.1, wood: 0.3, concrete: 0.05, checker: 0.05, color: 0.1, photo: 0.4}
  photo_extent_per_height: [1.5, 6.0]

light:
  ambient: [0.15, 0.8]
  intensity: [1.0, 3.5]

labels:
  min_visible_fraction: 0.6       # a 2x4 cut in half looks like a 2x2, which is not the load
