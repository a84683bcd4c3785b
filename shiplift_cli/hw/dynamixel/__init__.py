"""Dynamixel arms: the driver (``driver.py``), its YAML configuration (``config.py``), the
protocol constants and the SDK extensions (``protocol.py``, ``port.py``), the trajectory
streamer (``stream.py``), and the simulated bus beside them (``sim.py``)."""
