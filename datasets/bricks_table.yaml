# The table recipe: the paper's view (0.3-1.2 m, 30-70 deg) over a cluttered table, with the
# cases its real photos broke on (issue 26): loads stacked on one another, standing on an end
# or lying on their studs, packed against Duplo that is not the load (2x2s above all, often in
# the class colours), on real-photo floors. For training toward one box per load and no box
# on a 2x2:
#   shiplift dataset generate --recipe datasets/bricks_table.yaml --out data/table \
#       --backgrounds ../shared/real/desk_negatives/images
# Only the keys that change are given; the rest comes from bricks.yaml.

bricks:
  count: [1, 8]
  touch_prob: 0.4
  stack_prob: 0.15                # on an earlier load's studs, aligned or crossed
  on_end_prob: 0.08
  upside_down_prob: 0.08
  hollow_stud_prob: 0.7           # real Duplo studs are tubes

distractors:
  count: [1, 6]
  shapes: {duplo_2x2: 0.45, duplo_2x3: 0.1, duplo_1x4: 0.1, duplo_2x4: 0.05, cylinder: 0.15,
           box: 0.15}
  class_color_prob: 0.5           # a red, green or blue 2x2 is still not the load
  hollow_stud_prob: 0.7
  touch_prob: 0.4
  stack_prob: 0.25                # a 2x2 on a load: one load, one box
  on_end_prob: 0.1
  upside_down_prob: 0.1

ground:
  textures: {noise: 0.1, wood: 0.25, concrete: 0.1, checker: 0.1, color: 0.1, photo: 0.35}
