"""What the RH8DR hand backends share: the hand's data table, the objects' geometry, the
actuation and synergy law, and the episode rules with their worker-process vector env."""
