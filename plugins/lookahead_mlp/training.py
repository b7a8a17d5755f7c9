"""Supervised fitting of a :class:`~lookahead_mlp.models.DeltaDynamics` (Adam, early stop).

The loop: dataset statistics for the normalisers from one pass over the training split;
then epochs of Adam steps on the normalised-delta MSE; after each epoch the validation
loss decides early stopping and learning-rate decay; the best and the last weights are
saved as checkpoints, and the best ones are restored at the end.
"""

from __future__ import annotations

import copy
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from lookahead_cli.contracts import TrainContext
from lookahead_cli.data.reader import DatasetSplits, Split
from lookahead_cli.data.schema import check_layout
from lookahead_cli.errors import UserError

from .models import DeltaDynamics


def to_tensors(batch: dict[str, np.ndarray], device: torch.device
               ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """``(state, action, next_state)`` of a numpy batch as float32 tensors on ``device``."""
    return tuple(torch.from_numpy(np.ascontiguousarray(batch[k], dtype=np.float32)).to(device)
                 for k in ("state", "action", "next_state"))  # type: ignore[return-value]


def check_data(model: DeltaDynamics, data: DatasetSplits) -> None:
    """Refuse a dataset whose layout or action size differs from the model's.

    Raises:
        UserError: one line naming both layouts (or both action sizes).
    """
    check_layout(model.layout, data.layout, f"the {model.plugin} model",
                 f"dataset {data.dataset.path}")
    if data.action_size != model.action_size:
        raise UserError(f"dataset {data.dataset.path} has actions of {data.action_size} values "
                        f"but the {model.plugin} model takes {model.action_size}")
    if data.train.num_transitions < 2:
        raise UserError(f"dataset {data.dataset.path}: the training split has "
                        f"{data.train.num_transitions} transition(s); collect more data")


def fit_normalizers(model: DeltaDynamics, split: Split, batch_size: int = 65536) -> None:
    """Dataset statistics of inputs and deltas from one pass over ``split``."""
    for batch in split.iter_batches(batch_size):
        model.update_normalizers(*to_tensors(batch, model.device))


@torch.no_grad()
def split_loss(model: DeltaDynamics, split: Split, batch_size: int = 8192) -> float:
    """Mean normalised-delta MSE of ``split`` in eval mode (no auxiliary term)."""
    model.net.eval()
    total, count = 0.0, 0
    for batch in split.iter_batches(batch_size):
        s, a, n = to_tensors(batch, model.device)
        total += float(model.loss(s, a, n)) * len(s)
        count += len(s)
    return total / max(count, 1)


def fit(model: DeltaDynamics, data: DatasetSplits, options: Any, ctx: TrainContext
        ) -> dict[str, Any]:
    """Fit ``model`` on ``data.train`` with early stopping on ``data.val``.

    Args:
        model: a new model (its normalisers are fitted here).
        data: the dataset's splits.
        options: the plugin's options (training fields of
            :class:`~lookahead_mlp.options.MLPOptions`).
        ctx: run directory (checkpoints go to ``run_dir/checkpoints/{best,last}``), seed,
            ``log(step, metrics)`` called after every epoch, ``should_stop()`` polled
            after every batch.

    Returns:
        a summary: epochs run, best epoch, best validation loss, why it stopped, steps,
        seconds.

    Raises:
        UserError: a dataset whose layout or action size differs from the model's.
    """
    check_data(model, data)
    torch.manual_seed(ctx.seed)
    started = time.perf_counter()
    if int(model.net.state_norm.count) == 0:
        fit_normalizers(model, data.train)
    aux_weight = float(getattr(options, "joint_loss_weight", 0.0))
    opt = torch.optim.Adam(model.net.parameters(), lr=options.learning_rate,
                           weight_decay=options.weight_decay)
    checkpoints = Path(ctx.run_dir) / "checkpoints"
    has_val = data.val.num_transitions > 0
    best, best_epoch, bad, since_decay = math.inf, 0, 0, 0
    best_state = copy.deepcopy(model.net.state_dict())
    step, epoch, reason = 0, 0, "max_epochs"
    lr = options.learning_rate
    for epoch in range(1, options.max_epochs + 1):
        model.net.train()
        running, seen = 0.0, 0
        for i, batch in enumerate(data.train.iter_batches(
                options.batch_size, shuffle=True, seed=ctx.seed * 100_003 + epoch)):
            if len(batch["state"]) < 2:  # BatchNorm needs two rows
                continue
            s, a, n = to_tensors(batch, model.device)
            loss = model.loss(s, a, n, aux_weight)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            if options.grad_clip > 0:
                torch.nn.utils.clip_grad_norm_(model.net.parameters(), options.grad_clip)
            opt.step()
            step += 1
            running += float(loss.detach()) * len(s)
            seen += len(s)
            if ctx.should_stop() or (options.steps_per_epoch
                                     and i + 1 >= options.steps_per_epoch):
                break
        train_loss = running / max(seen, 1)
        val_loss = split_loss(model, data.val) if has_val else train_loss
        if val_loss < best * (1.0 - options.min_improvement):
            best, best_epoch, bad, since_decay = val_loss, epoch, 0, 0
            best_state = copy.deepcopy(model.net.state_dict())
            model.save(checkpoints / "best")
        else:
            bad += 1
            since_decay += 1
            if options.lr_decay_patience and since_decay >= options.lr_decay_patience:
                lr *= options.lr_decay_factor
                for group in opt.param_groups:
                    group["lr"] = lr
                since_decay = 0
        model.save(checkpoints / "last")
        ctx.log(step, {"epoch": epoch, "train_loss": train_loss, "val_loss": val_loss,
                       "best_val_loss": best, "lr": lr})
        if ctx.should_stop():
            reason = "interrupted"
            break
        if bad >= options.patience:
            reason = "early_stopping"
            break
    model.net.load_state_dict(best_state)
    model.net.eval()
    return {"epochs": epoch, "best_epoch": best_epoch, "best_val_loss": best,
            "stopped": reason, "steps": step, "seconds": time.perf_counter() - started,
            "num_parameters": model.num_parameters(), **data.describe()}
