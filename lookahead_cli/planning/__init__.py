"""Model-Based Lookahead planning (the paper method) and its planner plugin."""
