"""The ``oracle`` dynamics plugin: the simulator itself as the planner's model."""
