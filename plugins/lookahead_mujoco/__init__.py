"""The ``mujoco`` simulator plugin: the RH8DR hand and its objects in MuJoCo."""
