# UiAbot: the differential-drive mobile robot of the paper (III-A, Fig. 1, ref. [16]) carrying the
# ViperX-300 5DOF arm and the RealSense L515 camera.
#
# The paper gives no dimensions; the numbers below are assumptions for a robot of the UiAbot's
# size (about 0.4 m across), chosen so the simulated demo is plausible. Replace them with your
# own robot's values (shiplift reads any file of this shape through --robot / load_uiabot(path)).
# SI units: metres, radians, seconds, but poses: {xyz: [x, y, z], rpy_deg: [roll, pitch, yaw]}
# (metres, degrees, ZYX) of the child frame in base_link (x forward, y left, z up, REP-103), the
# notation of every shiplift config file.
name: uiabot
description: UiAbot differential-drive robot with ViperX-300 5DOF and RealSense L515 (assumed values)

drive:
  wheel_radius: 0.05          # [m]
  track_width: 0.30           # distance between the wheel contact points [m]
  max_wheel_speed: 9.0        # [rad/s] at the wheel (0.45 m/s)
  max_linear_speed: 0.35      # [m/s] navigation limit
  max_angular_speed: 1.5      # [rad/s]
  max_linear_accel: 0.5       # [m/s^2]
  max_angular_accel: 2.5      # [rad/s^2]
  footprint_radius: 0.22      # circular footprint; the costmap's inscribed radius [m]

odometry:
  slip_std: 0.03              # per-wheel relative slip, ground speed = wheel speed * (1 + N(0, slip_std))
  encoder_std: 0.02           # wheel-speed noise of the encoders [rad/s]

localization:                 # stands in for AMCL against the map: est = true + AR(1) error
  std: [0.02, 0.02, 0.01]     # x [m], y [m], yaw [rad]
  correlation_time: 1.0       # [s]

laser:                        # 2-D range sensor the obstacle layer uses (sees what the map lacks)
  mount: {xyz: [0.0, 0.0, 0.25]}
  beams: 180
  fov: 6.283185307179586      # [rad], centred on base_link x
  range_min: 0.15             # [m]
  range_max: 4.0              # [m]
  noise_std: 0.01             # [m]
  rate: 5.0                   # [Hz] (Nav2 local costmap update 5 Hz)

frames:
  base_to_arm_base: {xyz: [0.12, 0.0, 0.20]}               # vx300/base_link on the front of the deck
  base_to_camera:                                          # L515 camera_link (x forward)
    xyz: [0.20, 0.0, 0.38]
    rpy_deg: [0, 34.37746770784939, 0]                     # pitched down by 0.6 rad

# Where carried bricks sit on the deck (centre of the brick's bottom face), behind the arm
# (none straight behind the arm: that needs waist = pi, just past the +/-3.14158 limit)
deck_slots:
  - {xyz: [-0.08, -0.08, 0.20]}
  - {xyz: [-0.08, 0.08, 0.20]}
  - {xyz: [-0.17, -0.06, 0.20]}
  - {xyz: [-0.17, 0.06, 0.20]}
