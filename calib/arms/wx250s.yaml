# Interbotix WidowX-250 6DOF (wx250s): standard DH model of the paper's Table I (eq. 15-16).
#
# Sources (numbers, Interbotix sign convention, metres and radians):
#   - interbotix_xs_modules/xs_robot/mr_descriptions.py (Interbotix/interbotix_ros_toolboxes,
#     humble branch): PoE home pose M = (0.458325, 0, 0.36065) and screw axes.
#   - interbotix_xsarm_descriptions/urdf/wx250s.urdf.xacro (Interbotix/interbotix_ros_manipulators):
#     joint origins (waist z 0.072 + shoulder z 0.03865 = d1; elbow x 0.04975, z 0.25 from the
#     shoulder; forearm 0.175 + wrist 0.075 = d4; 0.065 + 0.043 + 0.023 + 0.027575 = dg to
#     ee_gripper_link) and joint limits.
# Convention: theta_i = offset_i + sign_i * q_i, where q is the Interbotix joint angle and
# sign = S = diag(1, -1, -1, 1, -1, 1) (q_DH = S q). T_interbotix(q) = T_DH(S q) tool, with
# tool = Ry(-pi/2): the DH tool z axis points along the gripper, Interbotix's x.
# Values are expressions over `parameters` (+, -, *, /, **, pi, sqrt, atan, atan2).
name: wx250s
description: Interbotix WidowX-250 6DOF (paper Table I)
joint_names: [waist, shoulder, elbow, forearm_roll, wrist_angle, wrist_rotate]
parameters:
  d1: 0.072 + 0.03865                      # 0.11065
  elbow_x: 0.04975
  elbow_z: 0.25
  a2: sqrt(elbow_x**2 + elbow_z**2)        # 0.254902
  phi: atan2(elbow_x, elbow_z)             # 0.196434
  d4: 0.175 + 0.075                        # 0.25
  dg: 0.065 + 0.043 + 0.023 + 0.027575     # 0.158575
# Table I: link i: d, a, alpha, theta = offset + sign * q
links:
  - {d: d1, a: 0,  alpha: pi/2,  offset: 0,           sign: 1}
  - {d: 0,  a: a2, alpha: 0,     offset: pi/2 - phi,  sign: -1}
  - {d: 0,  a: 0,  alpha: pi/2,  offset: phi,         sign: -1}
  - {d: d4, a: 0,  alpha: -pi/2, offset: 0,           sign: 1}
  - {d: 0,  a: 0,  alpha: pi/2,  offset: 0,           sign: -1}
  - {d: dg, a: 0,  alpha: 0,     offset: pi,          sign: 1}
tool: {rpy_deg: [0, -90, 0]}               # H_6_g = Ry(-pi/2): DH {6} -> ee_gripper_link
# URDF limits (Interbotix convention) [rad]; firmware velocity limit [rad/s]
q_min: [-3.14158, -1.88496, -2.14675, -3.14158, -1.74533, -3.14158]
q_max: [3.14158, 1.98968, 1.60570, 3.14158, 2.14675, 3.14158]
qd_max: [pi, pi, pi, pi, pi, pi]
q_home: [0, 0, 0, 0, 0, 0]                 # Interbotix "home": FK = M
