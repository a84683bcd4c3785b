"""The RealSense camera: the device source (``device.py``), its frames as ROS 2 messages
(``ros.py``) and its simulated twin (``sim.py``, the serial ``sim``)."""
