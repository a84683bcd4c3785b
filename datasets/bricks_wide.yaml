# The wide recipe: the views and scenes real cameras meet beyond the paper's (issue 26).
#   shiplift dataset generate --recipe datasets/bricks_wide.yaml --out data/wide \
#       --backgrounds ../shared/real/desk_negatives/images
# Only the keys that change are given; the rest comes from bricks.yaml, which stays the paper's
# nominal view (0.3-1.2 m, 30-70 deg). Here the camera comes down to a wrist camera's
# 12 cm and looks straight down; the floor is often a real photo (a desk, a table, a cloth);
# Duplo that is not the load (2x2, 2x3, 1x4 in the class colours too, 2x4 in other colours)
# and objects in brick colours (jars, boxes) stand beside the load; some images hold no load.

camera:
  height_m: [0.12, 0.6]           # a wrist camera over a table .. a near tabletop view
  tilt_deg: [45, 90]              # 90: straight down (the nominal recipe covers the rest)

bricks:
  count: [0, 6]                   # an image without the load now and then: hard negatives
  touch_prob: 0.4
  border_margin: 0.0              # centres inside the image
  hollow_stud_prob: 0.7           # real Duplo studs are tubes; some closed ones keep the paper's

distractors:
  count: [1, 7]
  shapes: {duplo_2x2: 0.35, duplo_2x3: 0.1, duplo_1x4: 0.1, duplo_2x4: 0.1, cylinder: 0.2,
           box: 0.15}
  class_color_prob: 0.5           # half of them red, green or blue
  hollow_stud_prob: 0.7
  near_brick_prob: 0.6

ground:
  textures: {noise: 0.1, wood: 0.15, concrete: 0.1, checker: 0.1, color: 0.1, photo: 0.45}

light:
  ambient: [0.12, 0.8]
  intensity: [1.0, 3.5]

labels:
  min_visible_fraction: 0.6       # a 2x4 cut in half looks like a 2x2, which is not the load
