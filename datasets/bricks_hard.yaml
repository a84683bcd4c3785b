# Hard cases of datasets/bricks.yaml, for oversampling them in training:
#   shiplift dataset generate --recipe datasets/bricks_hard.yaml --out data/bricks_hard
# Only the keys that change are given; the rest comes from bricks.yaml. Every range lies inside
# the shipped one, so these scenes are bricks.yaml scenes, drawn more often where the shipped
# detector misses most (MODEL_CARD.md, run 7: bricks under 75 % visible, boxes under 32x32 px,
# touching bricks of one colour, bricks on floors of their own hue).

camera:
  height_m: [0.6, 1.2]            # higher and flatter: farther, smaller bricks
  tilt_deg: [30, 50]

bricks:
  count: [4, 8]                   # more bricks: more touching and hiding one another
  touch_prob: 0.6

distractors:
  count: [2, 5]
  near_brick_prob: 0.9            # most distractors stand in front of a brick

ground:                           # more single-colour and wood floors (brick-like hues)
  textures: {noise: 0.15, wood: 0.3, concrete: 0.15, checker: 0.1, color: 0.3}
