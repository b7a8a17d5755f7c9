"""Task mathematics shared by simulators and the planner."""
