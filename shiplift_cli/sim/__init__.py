"""The simulated world: ship deck on the Stewart platform, shore, port."""
