# PPO on gymnasium's Pendulum-v1 through the `gym` simulator plugin: the learning
# benchmark of the ppo plugin (random actions score about -1200 an episode).
#
#   lookahead train-policy --config examples/ppo-pendulum.yaml
#   lookahead benchmark train --config examples/ppo-pendulum.yaml --steps 150000 \
#       --set target_reward=-400
sim:
  name: gym
  options:
    env_id: Pendulum-v1
policy:
  name: ppo
  options:
    trunk_units: [64, 64]   # a 3-value observation needs no 512-256-128 network
    reward_scale: 0.1       # Pendulum's rewards are -16..0 a step
    horizon_length: 32      # 8 envs x 32 steps: 256 samples an update,
    num_minibatches: 4      # in mini-batches of 64 (2 of 128 learned slower, measured)
num_envs: 8
steps: 150000
keep_transitions: false
