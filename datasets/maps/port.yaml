image: port.pgm
mode: trinary
resolution: 0.02
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
areas:
  home:
    pose: [7.0, 4.8, 3.141593]
    note: start and parking pose in the north-east yard
  pickup:
    pose: [1.0, 4.3, 1.570796]
    rect: [0.1, 3.45, 2.75, 5.9]
    note: pick-up area (room); robot pose facing the bricks
  bricks:
    rect: [0.75, 4.65, 1.25, 4.95]
    note: floor zone in front of the pick-up pose where the scenario puts bricks
  corridor:
    pose: [4.2, 4.6, 0.0]
    rect: [2.85, 3.9, 5.6, 5.3]
    note: corridor with pallets at (3.75, 4.05) and (4.75, 5.15)
  shore:
    pose: [6.8, 2.0, -1.570796]
    rect: [4.5, 1.2, 7.9, 3.0]
    note: quay; robot pose facing the water, drop zone ahead
  drop:
    rect: [6.5, 1.25, 7.1, 1.5]
    note: shore drop zone on the quay edge, within the WidowX's reach
  dock:
    pose: [6.8, 0.8, 1.570796]
    rect: [6.45, 0.45, 7.15, 1.15]
    note: Stewart platform with the WidowX-250 (ship deck); pose of its base
