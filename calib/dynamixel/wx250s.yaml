# WidowX-250 6DOF (wx250s) on Dynamixel Protocol 2.0: servo IDs, models, shadows, firmware limits.
# Source: Interbotix interbotix_xsarm_control/config/wx250s.yaml and the URDF
# (/work/shared/reference/interbotix_arms.md). Angles [rad], speeds [rad/s], ticks 0..4095.
# Joint limits (q_min, q_max, qd_max) mirror calib/arms/wx250s.yaml; when the arm model is
# merged, shiplift_cli.arm.load_arm("wx250s") is the reference and these must agree with it.
model: wx250s
port: /dev/ttyDXL          # Interbotix udev rule (U2D2, latency_timer 1 ms)
baudrate: 1000000          # [bit/s]
arm_mode: velocity         # default Operating_Mode for the arm joints: position | velocity
shadow_tolerance: 20       # [ticks] largest |master - shadow| Present_Position accepted
qd_max: 3.14159            # [rad/s] every joint (firmware Velocity_Limit 131 x 0.229 rpm)
# Each joint: Interbotix name, master ID, servo model, optional shadow ID, firmware
# Min/Max_Position_Limit [ticks], sign (+1/-1) and offset [rad] of the map
#   q = sign * (ticks - 2048) * 2 pi / 4096 + offset.
joints:
  - {name: waist,        id: 1, servo: XM430-W350, ticks: [0, 4095],   q_min: -3.14158, q_max: 3.14158, sign: 1, offset: 0.0}
  - {name: shoulder,     id: 2, servo: XM430-W350, shadow: 3, ticks: [819, 3345], q_min: -1.88496, q_max: 1.98968, sign: 1, offset: 0.0}
  - {name: elbow,        id: 4, servo: XM430-W350, shadow: 5, ticks: [648, 3094], q_min: -2.14675, q_max: 1.60570, sign: 1, offset: 0.0}
  - {name: forearm_roll, id: 6, servo: XM430-W350, ticks: [0, 4095],   q_min: -3.14158, q_max: 3.14158, sign: 1, offset: 0.0}
  - {name: wrist_angle,  id: 7, servo: XM430-W350, ticks: [910, 3447], q_min: -1.74533, q_max: 2.14675, sign: 1, offset: 0.0}
  - {name: wrist_rotate, id: 8, servo: XL430-W250, ticks: [0, 4095],   q_min: -3.14158, q_max: 3.14158, sign: 1, offset: 0.0}
shadows:
  - {id: 3, master: 2, servo: XM430-W350}   # shoulder_shadow: Drive_Mode reverse, Secondary_ID 2
  - {id: 5, master: 4, servo: XM430-W350}   # elbow_shadow
# The XL430-W250 has no current control: the gripper runs in PWM mode.
gripper: {name: gripper, id: 9, servo: XL430-W250, mode: pwm, limit: 885, sign: 1, offset: 0.0}
