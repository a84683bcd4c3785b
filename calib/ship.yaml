# The simulated ship (paper III-E2, Fig. 12 and 15): the WidowX-250 6DOF on the Stewart
# platform's tool plate, a shore beside it with a brick, and a slot on the deck.
# Frames: {n} the platform tool in neutral (fixed, the world of this scene; x, y horizontal,
# z up), {t} the moving tool plate, {0} the arm base. Lengths [m], angles [deg].
arm: wx250s
stewart: default            # calib/stewart/default.yaml, or a path
mount:                      # H_t_0: arm base on the tool plate
  xyz: [0.0, 0.0, 0.005]    # a 5 mm adapter plate
  rpy_deg: [0, 0, 0]
brick:                      # the brick on the shore, H_n_brick (origin at its centre, z up)
  xyz: [0.45, 0.0, 0.0146]  # shore level with the deck plate; centre 9.6 mm above it
  rpy_deg: [0, 0, 0]
  size: [0.0638, 0.0318, 0.0192]
deck_slot:                  # where the brick goes on the ship, H_t_slot (in the tool plate)
  xyz: [0.0, 0.42, 0.0146]  # on the deck board beside the arm, centre 9.6 mm above it
  rpy_deg: [0, 0, 90]
grasp:                      # H_brick_g: from the short side, gripper x (approach) along brick x
  xyz: [-0.0169, 0.0, 0.0]  # fingertips 15 mm into the brick from its -x end
  rpy_deg: [0, 0, 0]
  pre_grasp_back: 0.08      # approach start, behind the grasp along -x of the brick [m]
  lift: 0.06                # lift after closing [m]
  tolerance_m: 0.008        # capture region of the open gripper around the brick: a grasp
                            # succeeds when the gripper is this close when it closes
  tolerance_deg: 8.0
start_q: [0.0, -0.2, 0.4, 0.0, -0.9, 0.0]  # arm at the start [rad], Interbotix order; the
                            # wrist bent (not the singular home, where wrist_angle = 0)
gripper_time: 0.5           # opening or closing [s]
control:
  rate: 100                 # loop rate [Hz]
  fk_eps: 1.0e-4            # Algorithm 3's accuracy threshold [m] (the paper's 0.1 mm)








  kp: 10.0                  # joint position gain K_p [1/s]: crossover well below the 30 ms servo lag
  twist_filter: 0.3         # low-pass factor on the measured platform twist (0 = none, < 1)
servo:                      # Dynamixel X-series in velocity mode
  tau: 0.02                 # velocity lag [s]
  speed_limit: 3.14159      # [rad/s]
  ticks_per_rev: 4096
  delay_cycles: 1
