# `lookahead reproduce --profile paper`: the paper's scale, for the record. PPO on 8192
# environments for 50,000 steps each (409.6 M samples), all three objects, both
# actuations. On the PyBullet CPU simulator (a few hundred steps/s) training alone would
# take years; it needs a GPU simulator plugin (e.g. Isaac Gym / Isaac Lab as a
# `lookahead.simulators` entry point): set `sim.name` to it. Every field is described in
# `lookahead_cli/reproduce/profile.py`.
name: paper
description: The paper's scale (8192 environments, 409.6 M samples per policy).
warning: >-
  the paper profile trains on 8192 environments for 409.6 M samples per policy; it
  needs a GPU simulator plugin (set sim.name) and a GPU, and on the CPU pybullet
  simulator it would not finish.
objects: [cube, egg, parallelepiped]
actuations: [full, under]
sim:
  name: pybullet            # replace with a GPU simulator plugin
  options: {}
train:
  steps: 409600000          # 8192 envs x 50,000 steps (paper, "Obtaining the Policy")
  num_envs: 8192
  workers: 16
dataset:
  source: training          # the paper's datasets come from the training runs
fit:
  full: {name: modular}     # paper: modular model, fully actuated
  under: {name: mlp}        # paper: MLP, under-actuated
evaluate:
  episodes: 100             # not given in the paper
  num_envs: 16
  horizon: 2                # paper: H=2, N=1024, E=2
  trajectories: 1024
  elites: 2
  timing_steps: 200
generalize:
  density: 0.5..32          # paper table weight_cube
  density_objects: [cube]
  cross_object: true        # paper table guide: the cube's policy on egg, parallelepiped
  policy_object: cube
  episodes: 100
  num_envs: 16
  workers: null
cost:
  enabled: true
  horizon: [1, 2, 5]
  trajectories: [256, 1024]
  elites: [2]
  episodes: 20
  num_envs: 4
  timing_steps: 200
  workers: 1
