# Intel RealSense L515, colour stream at 640x480, in the ROS camera_info YAML layout
# (camera_calibration_parsers), so `shiplift` reads a file saved from a real robot unchanged.
#
# Why 640x480 and not 1280x720: the detector letterboxes every frame to 640 px anyway (paper
# Algorithm 1), the L515's depth sensor is natively 640x480 so depth aligned to colour needs no
# upsampling, 4:3 shows more floor in front of the robot than 16:9, and rendering, disk and
# training cost a third of 1280x720's. A 1280x720 file works too: the renderer takes any size.
#
# The intrinsics are typical factory values of an L515 colour sensor at this resolution (about
# 56 x 43 deg field of view), not one unit's calibration; replace this file with your camera's
# (`rs-enumerate-devices -c` or the wrapper's /camera/color/camera_info topic).
image_width: 640
image_height: 480
camera_name: realsense_l515_color
camera_matrix:
  rows: 3
  cols: 3
  data: [604.5, 0.0, 321.4, 0.0, 604.6, 246.2, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0.0, 0.0, 0.0, 0.0, 0.0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [604.5, 0.0, 321.4, 0.0, 0.0, 604.6, 246.2, 0.0, 0.0, 0.0, 1.0, 0.0]
