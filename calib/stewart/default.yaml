# Stewart platform geometry: a STAND-IN for the UiA desktop platform (paper III-C, Fig. 6).
#
# The UiA platform's dimensions are not published. These numbers describe a plausible desktop
# platform built on six Actuonix L16-50 linear actuators (pin-to-pin 118 mm fully retracted,
# 50 mm stroke, about 32 mm/s no-load at the 12 V / 35:1 gearing). Replace them with your own
# platform's numbers (`--geometry my_platform.yaml`) before trusting any limit check.
#
# How to measure a real platform (all in metres, in the frames below):
#   {b} base frame: origin at the centre of the base joint circle, z up, x toward the bisector of
#       the first base joint pair. {t} tool frame: origin at the centre of the tool joint circle,
#       axes parallel to {b} at home.
#   1. Measure each base joint centre A_i in {b} and each tool joint centre B_i in {t} (calipers
#      from the centre, or a CMM / photo of the plates), or give radius + pair angles as below.
#   2. Fully retract one actuator and measure pin-to-pin between the joint centres: leg_min.
#   3. stroke and speed_max from the actuator datasheet (check speed under load with a stopwatch).
#   4. Leave home_height: auto (mid-stroke on every leg) or measure the height of {t} over {b}
#      with all legs at the position the firmware calls "home".
# Leg i runs from A_i to B_i; with radius/pair-angle input each base joint is paired with the
# nearest tool joint (the usual 6-6 zig-zag), and legs are numbered by base joint angle.
name: L16-50 stand-in (not the UiA platform's published geometry)
base:                       # A_i in {b}
  radius: 0.100             # [m]
  pair_angles_deg: [0, 120, 240]
  half_spread_deg: 12       # joints of a pair at centre +/- this angle
tool:                       # B_i in {t}
  radius: 0.075             # [m]
  pair_angles_deg: [60, 180, 300]
  half_spread_deg: 12
# Alternatively give the points directly (overrides radius/angles):
#   base_points: [[x, y, z], ... six rows]   # [m]
#   tool_points: [[x, y, z], ... six rows]   # [m]
leg_min: 0.118              # L_min, pin-to-pin length at q = 0 [m]  (eq. 5)
stroke: 0.050               # q in [0, stroke] [m]
speed_max: 0.032            # |q_dot| limit per actuator [m/s]
home_height: auto           # z of {t} in {b} at home [m]; auto = every leg at mid-stroke
cond_max: 100.0             # singularity guard: largest allowed condition number of J_inv
actuator_tau: 0.05          # first-order lag of the actuator position loop [s] (simulation)
feedback_noise: 2.0e-5      # std of the potentiometer feedback [m] (simulation)
