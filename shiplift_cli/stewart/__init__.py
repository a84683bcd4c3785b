"""Stewart platform kinematics (paper III-C, eq. 1-14, Algorithm 3)."""
