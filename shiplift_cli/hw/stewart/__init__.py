"""The Stewart platform over its serial line: the protocol (``protocol.py``), the driver
(``driver.py``), the timed player (``play.py``), and the simulated device beside them
(``sim.py``)."""
