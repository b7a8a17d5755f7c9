# `lookahead reproduce --profile cpu`: the study on one object and actuation, sized for a
# 2-core machine (measured times are in docs/reproduce.md). Each more object or
# actuation (--objects cube,egg,parallelepiped --actuations full,under) adds its own
# train, fit and evaluation stages. Budgets are far below the paper's (409.6 M samples); see
# docs/reproduce.md. Every field is described in `lookahead_cli/reproduce/profile.py`.
name: cpu
description: One object and actuation on a 2-core CPU machine in about half an hour.
objects: [cube]
actuations: [full]
sim:
  name: pybullet
  options: {}
train:
  steps: 1000000            # paper: 409.6 M samples
  num_envs: 32              # paper: 8192
  workers: 2                # simulator processes (sim.options.num_workers)
  max_transitions: 1000000  # all of them (~0.6 kB each, gzip-compressed)
  torch_threads: 1          # the learner's threads (train-policy's default too); the two
                            # simulator workers need the cores
dataset:
  source: training          # the training transitions, as the paper
fit:
  full:                     # paper: modular model for the fully-actuated hand
    name: modular
    options: {joint_embedding_size: 4, steps_per_epoch: 400}
  under:                    # paper: the MLP for the under-actuated hand
    name: mlp
    options: {steps_per_epoch: 400}
  epochs: 25                # 25 x 400 gradient steps, as the shipped models
  torch_threads: 1          # 2 threads ran several times slower while other stages ran
evaluate:
  episodes: 20
  num_envs: 4
  horizon: 2                # paper: H=2, N=1024, E=2
  trajectories: 1024
  elites: 2
  timing_steps: 50
generalize:
  density: 0.5..32          # paper: 0.5, 1, 2, 4, 8, 16, 32
  density_objects: [cube]   # paper: the cube only
  cross_object: true        # with --objects cube,egg,parallelepiped
  policy_object: cube
  episodes: 8
  num_envs: 4
  workers: 1
cost:
  enabled: true
  horizon: [1, 2]
  trajectories: [256, 1024]
  elites: [2]
  episodes: 4
  num_envs: 4
  timing_steps: 50
  workers: 1                # one cell at a time: timings do not compete
