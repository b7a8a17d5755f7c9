seed: 0
device: auto
dataset: /work/runs/s25/EU5-col/transitions.h5
dynamics:
  name: modular
  options:
    hidden_size: 256
    num_blocks: 3
    dropout: 0.0
    learning_rate: 0.001
    weight_decay: 0.0
    batch_size: 1024
    max_epochs: 30
    steps_per_epoch: 0
    patience: 10
    min_improvement: 0.001
    lr_decay_patience: 4
    lr_decay_factor: 0.5
    grad_clip: 10.0
    joint_hidden_size: 32
    joint_num_blocks: 2
    joint_embedding_size: 0
    joint_actuator: null
    joint_loss_weight: 0.5
split:
  val: 0.1
  test: 0.1
  seed: 0
max_memory_gb: 2.0
open_loop_steps:
- 1
- 2
- 5
- 20
open_loop_windows: 4096
eval_max_transitions: 1000000
plot_steps: 200
plot_restart_every: 20
check_simulator: true
tensorboard: true
torch_threads: 1
