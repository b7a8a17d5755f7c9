"""lookahead: Model-Based Lookahead RL (PPO-MPC) for in-hand manipulation."""

__version__ = "0.1.0"
