"""Options of the ``mlp`` and ``modular`` dynamics plugins (architecture and training).

The paper (Lopes et al., section "Obtained the Dynamics Model") fixes the block (Linear,
BatchNorm, ReLU, Dropout 20%) and the optimiser (Adam); it gives no widths, depth, rate
or batch size. The defaults here are modest so that the planner's batches of
``envs * 1024`` states stay fast: at the defaults the ``mlp`` model on the 61-value
fully-actuated state is about 0.16 M parameters.
"""

from __future__ import annotations

from typing import Optional

from pydantic import Field

from lookahead_cli.config import Options


class MLPOptions(Options):
    """Options of the ``mlp`` model: the paper's repeated MLP block, trained with Adam."""

    hidden_size: int = Field(256, gt=0, description="Width of every block (the paper gives "
                             "none; kept modest for planning speed).")
    num_blocks: int = Field(3, ge=1, description="Blocks of Linear, BatchNorm1d, ReLU, "
                            "Dropout (paper's block; its count is not given).")
    dropout: float = Field(0.2, ge=0.0, lt=1.0, description="Dropout probability after every "
                           "block (paper: 20%).")
    learning_rate: float = Field(1e-3, gt=0.0, description="Adam step size (paper: Adam; "
                                 "rate not given; 1e-3 is Adam's usual default).")
    weight_decay: float = Field(0.0, ge=0.0, description="Adam L2 weight decay.")
    batch_size: int = Field(512, ge=2, description="Transitions per gradient step.")
    max_epochs: int = Field(200, ge=1, description="Upper bound on passes over the training "
                            "split (early stopping usually ends sooner).")
    steps_per_epoch: int = Field(0, ge=0, description="Gradient steps per epoch; 0 is one "
                                 "full pass over the training split.")
    patience: int = Field(10, ge=1, description="Stop after this many epochs without a better "
                          "validation loss.")
    min_improvement: float = Field(1e-3, ge=0.0, description="Relative decrease of the "
                                   "validation loss that counts as better.")
    lr_decay_patience: int = Field(4, ge=0, description="Multiply the rate by "
                                   "lr_decay_factor after this many epochs without a better "
                                   "validation loss (0: never).")
    lr_decay_factor: float = Field(0.5, gt=0.0, le=1.0, description="Factor of that decay.")
    grad_clip: float = Field(10.0, ge=0.0, description="Clip the gradient norm to this "
                             "(0: no clipping).")


class ModularOptions(MLPOptions):
    """Options of the ``modular`` model: a shared single-joint model feeding the MLP."""

    joint_hidden_size: int = Field(32, gt=0, description="Width of the single-joint model's "
                                   "blocks (applied to every joint).")
    joint_num_blocks: int = Field(2, ge=1, description="Blocks of the single-joint model.")
    joint_embedding_size: int = Field(0, ge=0, description="Size of a learned per-joint "
                                      "embedding added to the single-joint input; 0 keeps "
                                      "the paper's fully shared model (but see "
                                      "joint_actuator).")
    joint_actuator: Optional[list[int]] = Field(
        None, description="Actuator (action index) driving each joint, one per joint. "
        "Default: joint i <- action i when there are as many actions as joints; otherwise "
        "every joint sees the whole action vector plus a joint embedding (at least 4).")
    joint_loss_weight: float = Field(0.5, ge=0.0, description="Weight of the auxiliary loss "
                                     "on the single-joint model's own joint predictions.")
