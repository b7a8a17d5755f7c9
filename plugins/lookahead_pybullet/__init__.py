"""Built-in lookahead plugin package lookahead_pybullet."""
