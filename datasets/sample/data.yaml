# Ultralytics dataset file (no `path:`: Ultralytics then uses this file's folder)
# labels/ mirrors images/; classes are LEGO Duplo 2x4 bricks by colour
train: images/train
val: images/val
test: images/test
nc: 3
names:
  0: red
  1: green
  2: blue
