# The best recipe so far for turning the cube (issue 14; run j of docs/results.md §11):
# the goal curriculum with a lower bar and demotion, resting spawns, potential-based
# progress shaping, the object's angular velocity in the state, an exploration floor and
# a bounds loss strong enough to keep the mean actions inside [-1, 1], on MuJoCo for its
# speed (32 copies, one core).
#
#   lookahead train-policy --config examples/cube-turning-mujoco.yaml --run-dir runs/cube-j
#   lookahead benchmark learn runs/cube-j --every 10 --episodes 16 --num-envs 16 \
#       --set sim.options.task.goal_mode=vertical
#
# It does not yet reach the paper's goals (see docs/results.md §11 for what it reaches).
# Its yaw stage reached 3.2 yaw goals per episode only after more training from its
# weights with 128 copies and 4 minibatches (8,192 samples an update): that run's whole
# config is examples/training/cube-yaw-large-batch-mujoco/config.yaml (§11, Fourth session).
sim:
  name: mujoco
  options:
    object: cube
    actuation: full
    wrist_kv: 1.0          # run e's physics (the default became 4 after run d started)
    task:
      spawn_mode: resting   # a face down: no toppling in the first second
      progress_scale: 20.0  # pays each step toward the goal (0: the paper's reward)
      include_angular_velocity: true  # the object's angular velocity in the state (run f)
policy:
  name: ppo
  options:
    min_log_std: -1.05      # action std >= 0.35 (it fell to 0.2 without, run c)
    bounds_loss_coef: 0.1   # 1e-4 (IsaacGymEnvs) let 69% of the means sit past the bounds
    save_every: 100         # a numbered checkpoint every 204,800 samples
    keep_checkpoints: 1000  # every numbered checkpoint, for benchmark learn
num_envs: 32
steps: 30000000
keep_transitions: false
curriculum:
  enabled: true
  promote_at: 0.45
  demote_at: 0.25
