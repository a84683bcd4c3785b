"""Interbotix arm kinematics: WidowX-250 6DOF and ViperX-300 5DOF (paper III-D, eq. 15-37)."""
