"""The RealSense camera: the device source (``device.py``) and its frames as ROS 2 messages
(``ros.py``)."""
