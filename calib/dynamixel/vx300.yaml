# ViperX-300 5DOF (vx300) on Dynamixel Protocol 2.0: servo IDs, models, shadows, firmware limits.
# Source: Interbotix interbotix_xsarm_control/config/vx300.yaml and the URDF
# (/work/shared/reference/interbotix_arms.md). Angles [rad], speeds [rad/s], ticks 0..4095.
# Joint limits (q_min, q_max, qd_max) mirror calib/arms/vx300.yaml; when the arm model is
# merged, shiplift_cli.arm.load_arm("vx300") is the reference and these must agree with it.
# The elbow and wrist_angle tick limits are floor(2048 + q_lim 4096 / 2 pi) of the URDF limits
# (the rule that reproduces every tick limit Interbotix publishes); the shoulder's is Interbotix's.
model: vx300
port: /dev/ttyDXL
baudrate: 1000000          # [bit/s]
arm_mode: position         # the paper runs the ViperX in position mode
shadow_tolerance: 20       # [ticks]
qd_max: 3.14159            # [rad/s]
joints:
  - {name: waist,        id: 1, servo: XM540-W270, ticks: [0, 4095],   q_min: -3.14158, q_max: 3.14158, sign: 1, offset: 0.0}
  - {name: shoulder,     id: 2, servo: XM540-W270, shadow: 3, ticks: [841, 2867], q_min: -1.85005, q_max: 1.25664, sign: 1, offset: 0.0}
  - {name: elbow,        id: 4, servo: XM540-W270, shadow: 5, ticks: [898, 3094], q_min: -1.76278, q_max: 1.60570, sign: 1, offset: 0.0}
  - {name: wrist_angle,  id: 6, servo: XM540-W270, ticks: [830, 3504], q_min: -1.86750, q_max: 2.23402, sign: 1, offset: 0.0}
  - {name: wrist_rotate, id: 7, servo: XM430-W350, ticks: [0, 4095],   q_min: -3.14158, q_max: 3.14158, sign: 1, offset: 0.0}
shadows:
  - {id: 3, master: 2, servo: XM540-W270}
  - {id: 5, master: 4, servo: XM540-W270}
# Interbotix runs every gripper in PWM mode; the XM430 here also allows mode: current (limit in
# Goal_Current units of 2.69 mA, Current_Limit 1193).
gripper: {name: gripper, id: 8, servo: XM430-W350, mode: pwm, limit: 885, sign: 1, offset: 0.0}
