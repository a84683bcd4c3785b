# The whole demo (paper III-A, IV-B, IV-C): the UiAbot fetches bricks from the pick-up area, drives
# to the shore past an obstacle that is not on its map, puts them on the quay; the WidowX on the
# Stewart platform picks them from the shore, compensating the waves, and puts them on the ship.
# Map frame {m} of datasets/maps/port.yaml; lengths [m], angles [deg]. Poses are written as in
# every shiplift config file, {xyz: [x, y, z], rpy_deg: [roll, pitch, yaw]} (ZYX); the robot's
# and the bricks' poses are on the floor (z, roll and pitch 0).
map: port                       # datasets/maps/port.yaml, or a Nav2 map YAML path
seed: 0
bricks: 3                       # how many bricks the scenario puts in the pick-up area
colors: [red, green, blue]      # cycled
brick_area: [0.84, 4.85, 1.16, 4.93]   # x0 y0 x1 y1 on the floor in front of the pick-up pose:
                                # where the camera sees a brick whole and the ViperX reaches it
                                # (tests/test_demo.py checks both)
brick_min_gap: 0.11             # centre-to-centre distance at least [m]
# brick_poses:                  # explicit poses instead of random ones
#   - {xyz: [1.0, 4.9, 0], rpy_deg: [0, 0, 30], color: red}
start: {xyz: [7.0, 4.8, 0], rpy_deg: [0, 0, 180]}        # robot start (base_link in {m})
pickup_pose: {xyz: [1.0, 4.3, 0], rpy_deg: [0, 0, 90]}   # where the robot stops to look at and
                                                         # pick the bricks
shore_pose: {xyz: [6.8, 1.75, 0], rpy_deg: [0, 0, -90]}  # where it stops on the quay, facing
                                                         # the water
obstacles:                      # put down while the robot picks: in the world, not on the map
  - {box: [4.2, 4.6, 0.3, 0.3]}  # a crate in the corridor (centre x y, sides x y [m])
drop_targets:                   # where the ViperX puts the bricks on the quay
  - {xyz: [6.65, 1.31, 0], rpy_deg: [0, 0, 90]}
  - {xyz: [6.80, 1.31, 0], rpy_deg: [0, 0, 90]}
  - {xyz: [6.95, 1.31, 0], rpy_deg: [0, 0, 90]}
dock:                           # the Stewart platform's neutral tool frame {n} in the map
  xyz: [6.8, 0.8, -0.005]       # the quay surface is level with the deck plate
  rpy_deg: [0, 0, 90]           # {n} x points at the quay (upright: yaw only)
dock_camera:                    # a fixed, calibrated camera looking at the drop zone: its
  xyz: [6.8, 0.95, 0.62]        # camera_link (x forward, REP-103) in {m}
  rpy_deg: [0, 60, 90]          # 60 deg below the horizon (pitch), looking along +y (at the quay)
ship_slots:                     # where the WidowX puts the bricks on the deck, in {t} (upright)
  - {xyz: [-0.07, 0.42, 0.0146], rpy_deg: [0, 0, 90]}
  - {xyz: [0.00, 0.42, 0.0146], rpy_deg: [0, 0, 90]}
  - {xyz: [0.07, 0.42, 0.0146], rpy_deg: [0, 0, 90]}
waves: {spectrum: jonswap, hs: 4.0, tp: 8.0, heading_deg: 25, scale_xyz: 0.01}
vx300:                          # the UiAbot's arm, position mode (III-E3)
  grasp_height: 0.012           # gripper above the brick origin for the top grasp [m]
  approach: 0.08                # above the grasp before going down [m]
  move_time: 2.0                # [s] per long motion, 1 s per short one
  tolerance_m: 0.010            # capture region of the open gripper (top grasp)
  tolerance_deg: 10
detector_conf: 0.25               # the detector's confidence threshold
pose_min_confidence: 0.5        # refuse a grasp on a pose estimate below this confidence
clutter: 0                      # distractor objects among the bricks (harder scenes)
light_intensity: 2.5            # the lamp (the renderer's default 2.5; lower is darker)
