"""Built-in lookahead plugin package lookahead_gym."""
