"""A template lookahead plugin package: a point-mass reaching task (simulator) and a
least-squares linear dynamics model, registered through entry points only."""

__version__ = "0.1.0"
