# Interbotix ViperX-300 5DOF (vx300): standard DH model of the paper's Table II (eq. 15-16).
#
# Sources (numbers, Interbotix sign convention, metres and radians):
#   - interbotix_xs_modules/xs_robot/mr_descriptions.py (Interbotix/interbotix_ros_toolboxes,
#     humble branch): PoE home pose M = (0.536494, 0, 0.42705) and screw axes.
#   - interbotix_xsarm_descriptions/urdf/vx300.urdf.xacro (Interbotix/interbotix_ros_manipulators):
#     joint origins (waist z 0.079 + shoulder z 0.04805 = d1; elbow x 0.05955, z 0.3 from the
#     shoulder; d4 = 0.30 elbow to wrist; 0.069744 + 0.042825 + 0.025875 + 0.0385 = dg to
#     ee_gripper_link) and joint limits.
# Convention: theta_i = offset_i + sign_i * q_i, where q is the Interbotix joint angle and
# sign = S = diag(1, -1, -1, -1, 1) (q_DH = S q). T_interbotix(q) = T_DH(S q) tool, with
# tool = Ry(-pi/2): the DH tool z axis points along the gripper, Interbotix's x.
# Values are expressions over `parameters` (+, -, *, /, **, pi, sqrt, atan, atan2).
name: vx300
description: Interbotix ViperX-300 5DOF (paper Table II)
joint_names: [waist, shoulder, elbow, wrist_angle, wrist_rotate]
parameters:
  d1: 0.079 + 0.04805                      # 0.12705
  elbow_x: 0.05955
  elbow_z: 0.3
  a2: sqrt(elbow_x**2 + elbow_z**2)        # 0.305853
  phi: atan2(elbow_x, elbow_z)             # 0.195953
  d4: 0.30
  dg: 0.069744 + 0.042825 + 0.025875 + 0.0385   # 0.176944
# Table II: link i: d, a, alpha, theta = offset + sign * q
links:
  - {d: d1, a: 0,  alpha: pi/2, offset: 0,               sign: 1}
  - {d: 0,  a: a2, alpha: 0,    offset: pi/2 - phi,      sign: -1}
  - {d: 0,  a: d4, alpha: 0,    offset: phi - pi/2,      sign: -1}
  - {d: 0,  a: 0,  alpha: pi/2, offset: pi/2,            sign: -1}
  - {d: dg, a: 0,  alpha: 0,    offset: pi,              sign: 1}
tool: {rpy_deg: [0, -90, 0]}               # H_5_g = Ry(-pi/2): DH {5} -> ee_gripper_link
q_min: [-3.14158, -1.85005, -1.76278, -1.86750, -3.14158]
q_max: [3.14158, 1.25664, 1.60570, 2.23402, 3.14158]
qd_max: [pi, pi, pi, pi, pi]
q_home: [0, 0, 0, 0, 0]
