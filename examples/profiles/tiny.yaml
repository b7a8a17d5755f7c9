# `lookahead reproduce --profile tiny`: every stage at toy scale, well under a minute on
# 2 cores. It checks the pipeline end to end (the e2e test runs it); its figures mean
# nothing. Every field is described in `lookahead_cli/reproduce/profile.py`.
name: tiny
description: Every stage at toy scale (8-step episodes, 64 training steps); a smoke test.
objects: [cube]
actuations: [full]
sim:
  name: pybullet
  options:
    task: {max_episode_steps: 8}
train:
  steps: 64
  num_envs: 2
  workers: 1
  policy:
    name: ppo
    options: {horizon_length: 8, trunk_units: [32]}
dataset:
  source: training          # the transitions train-policy kept (as the paper)
fit:
  full: {name: mlp, options: {hidden_size: 16, batch_size: 32}}
  under: {name: mlp, options: {hidden_size: 16, batch_size: 32}}
  epochs: 1
evaluate:
  episodes: 1
  num_envs: 1
  horizon: 2
  trajectories: 8
  elites: 2
  timing_steps: 2
generalize:
  density: [1, 4]
  density_objects: [cube]
  cross_object: true
  policy_object: cube
  episodes: 1
  num_envs: 1
  workers: 0                # cells in this process: no pool to start
cost:
  enabled: true
  horizon: [1]
  trajectories: [8]
  elites: [1]
  episodes: 1
  num_envs: 1
  timing_steps: 2
  workers: 0
