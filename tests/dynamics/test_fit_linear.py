"""A model fits a known linear system to near-zero error (relative to the deltas' scale)."""

from __future__ import annotations

import pytest
import torch
from lookahead_mlp.plugin import MLPDynamics, ModularDynamics

from lookahead_cli.contracts import TrainContext
from lookahead_cli.data import TransitionDataset
from lookahead_cli.data.model_errors import one_step_errors
from lookahead_cli.data.synthetic import TINY_LINEAR_LAYOUT, LinearSystem, write_linear_dataset

CPU = torch.device("cpu")


@pytest.fixture(scope="module")
def linear(tmp_path_factory):
    path = tmp_path_factory.mktemp("linear") / "lin.h5"
    system = LinearSystem.random(TINY_LINEAR_LAYOUT, 3, seed=1)
    write_linear_dataset(path, system, steps=2000, num_envs=8, seed=0)
    with TransitionDataset(path) as ds:
        yield ds


def _relative_errors(model, split):
    """RMSE of each predicted value over the std of its true one-step change."""
    data = split.arrays()
    state, action, nxt = (torch.from_numpy(data[k]) for k in ("state", "action", "next_state"))
    pred = model.predict(state, action)
    idx = model.parts.index
    rmse = (pred - nxt)[:, idx].pow(2).mean(0).sqrt()
    return rmse / (nxt - state)[:, idx].std(0), pred, nxt


@pytest.mark.parametrize("plugin, bound", [(MLPDynamics(), 0.06), (ModularDynamics(), 0.08)],
                         ids=["mlp", "modular"])
def test_fits_a_linear_system(linear, plugin, bound, tmp_path):
    torch.manual_seed(0)
    options = plugin.Options(hidden_size=64, num_blocks=1, dropout=0.0, learning_rate=3e-3,
                             batch_size=256, max_epochs=20, patience=20, lr_decay_patience=3)
    model = plugin.create(linear.layout, linear.action_size, options, CPU)
    splits = linear.split(val=0.1, test=0.1, seed=0)
    logged = []
    ctx = TrainContext(tmp_path, 0, CPU, 0, None, lambda step, row: logged.append(row),
                       lambda: False)
    summary = plugin.fit(model, splits, options, ctx)
    assert summary["best_val_loss"] == min(r["val_loss"] for r in logged)
    assert logged[-1]["val_loss"] < logged[0]["val_loss"] / 10
    relative, pred, nxt = _relative_errors(model, splits.test)
    # "the state does not change" is off by >= 1 std of the change; the fit by < 6 or 8 %
    # (a ReLU network's piecewise-linear fit of a linear map; an exactly linear model of
    # the same pipeline converges to 0)
    assert relative.max() < bound, relative
    # the previous-action part is copied exactly; the reported RMSE agrees with ours
    pa = linear.layout.slice("prev_action")
    assert torch.equal(pred[:, pa], nxt[:, pa])
    errors = one_step_errors(model, splits.test)
    idx = model.parts.index
    expected = float((pred - nxt)[:, idx].double().pow(2).mean().sqrt())
    assert errors["rmse"] == pytest.approx(expected, rel=1e-4)
    assert (tmp_path / "checkpoints" / "best" / "model.safetensors").exists()
