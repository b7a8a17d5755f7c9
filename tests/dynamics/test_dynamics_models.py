"""The mlp and modular models: prediction contract, persistence, layout checks."""

from __future__ import annotations

import json

import pytest
import torch
from lookahead_mlp.plugin import MLPDynamics, ModularDynamics

from lookahead_cli import registry
from lookahead_cli.contracts import StateLayout, TrainContext
from lookahead_cli.data import TransitionDataset
from lookahead_cli.data.synthetic import (
    TINY_LAYOUT,
    TINY_LINEAR_LAYOUT,
    LinearSystem,
    write_linear_dataset,
)
from lookahead_cli.errors import UserError

CPU = torch.device("cpu")
SMALL = {"hidden_size": 32, "num_blocks": 2}


def _model(plugin, layout=TINY_LAYOUT, actions=2, **options):
    return plugin.create(layout, actions, plugin.Options(**{**SMALL, **options}), CPU)


def _batch(layout=TINY_LAYOUT, actions=2, n=64, seed=0):
    g = torch.Generator().manual_seed(seed)
    state = torch.randn(n, layout.size, generator=g)
    action = torch.rand(n, actions, generator=g) * 2.4 - 1.2  # some outside [-1, 1]
    return state, action


def _randomise_normalizers(model, seed=0):
    g = torch.Generator().manual_seed(seed)
    for name in ("state_norm", "action_norm", "delta_norm"):
        norm = getattr(model.net, name)
        norm.mean.copy_(torch.randn(norm.mean.shape, generator=g, dtype=torch.float64))
        norm.var.copy_(torch.rand(norm.var.shape, generator=g, dtype=torch.float64) + 0.5)


@pytest.mark.parametrize("plugin", [MLPDynamics(), ModularDynamics()], ids=["mlp", "modular"])
def test_predict_contract(plugin):
    model = _model(plugin)
    _randomise_normalizers(model)
    state, action = _batch()
    model.net.train()  # predict must switch to eval mode itself
    out = model.predict(state, action)
    assert out.shape == state.shape and not out.requires_grad
    assert torch.equal(out, model.predict(state, action))  # deterministic (no dropout)
    # one row alone gives the same answer as inside the batch (BatchNorm in eval mode)
    assert torch.allclose(model.predict(state[3:4], action[3:4]), out[3:4], atol=1e-6)
    pa, q = TINY_LAYOUT.slice("prev_action"), TINY_LAYOUT.slice("object_quat")
    assert torch.equal(out[:, pa], action.clamp(-1, 1))  # the action itself, not predicted
    assert torch.allclose(out[:, q].norm(dim=1), torch.ones(len(out)), atol=1e-6)


@pytest.mark.parametrize("plugin", [MLPDynamics(), ModularDynamics()], ids=["mlp", "modular"])
def test_save_load_gives_identical_predictions(plugin, tmp_path):
    model = _model(plugin)
    _randomise_normalizers(model)
    state, action = _batch()
    model.save(tmp_path / "m")
    meta = json.loads((tmp_path / "m" / "model.json").read_text())
    assert meta["plugin"] == plugin.name and meta["layout"] == TINY_LAYOUT.to_dict()
    assert len(meta["normalizers"]["state_norm"]["mean"]) == TINY_LAYOUT.size
    loaded = plugin.load(tmp_path / "m", CPU)
    assert torch.equal(loaded.predict(state, action), model.predict(state, action))
    other = ModularDynamics() if plugin.name == "mlp" else MLPDynamics()
    with pytest.raises(UserError, match=f"saved by plugin '{plugin.name}'"):
        other.load(tmp_path / "m", CPU)
    (tmp_path / "m" / "model.safetensors").write_bytes(b"broken")
    with pytest.raises(UserError, match="cannot load"):
        plugin.load(tmp_path / "m", CPU)


def test_entry_points_load_the_plugins():
    assert isinstance(registry.load("dynamics", "mlp"), MLPDynamics)
    assert isinstance(registry.load("dynamics", "modular"), ModularDynamics)


def test_fit_refuses_a_dataset_of_another_layout(tmp_path):
    path = write_linear_dataset(tmp_path / "lin.h5", LinearSystem.random(TINY_LINEAR_LAYOUT, 3),
                                steps=30)
    plugin = MLPDynamics()
    model = _model(plugin)
    with TransitionDataset(path) as ds:
        ctx = TrainContext(tmp_path, 0, CPU, 0, None, lambda *a: None, lambda: False)
        with pytest.raises(UserError) as info:
            plugin.fit(model, ds.split(), model.options, ctx)
    message = str(info.value)
    assert TINY_LAYOUT.describe() in message and TINY_LINEAR_LAYOUT.describe() in message
    assert "lin.h5" in message and "\n" not in message


def test_modular_joint_mapping():
    # fully actuated: joint i <- action i; the single-joint input is (pos, vel, action)
    full = _model(ModularDynamics())
    assert full.net.actuator.tolist() == [0, 1]
    assert full.net.joint_net[0][0].in_features == 3
    # under-actuated (4 joints, 2 actions) without a map: whole action + joint embedding
    layout = StateLayout((("joint_pos", 4), ("joint_vel", 4), ("prev_action", 2)))
    under = _model(ModularDynamics(), layout=layout)
    assert under.net.actuator is None and under.net.embedding.shape == (4, 4)
    assert under.net.joint_net[0][0].in_features == 2 + 2 + 4
    state, action = _batch(layout)
    assert under.predict(state, action).shape == state.shape
    mapped = _model(ModularDynamics(), layout=layout, joint_actuator=[0, 0, 1, 1])
    assert mapped.net.actuator.tolist() == [0, 0, 1, 1]
    with pytest.raises(UserError, match="joint_actuator needs 4 action indices"):
        _model(ModularDynamics(), layout=layout, joint_actuator=[0, 5, 1, 1])
    with pytest.raises(UserError, match="needs joint_pos and joint_vel"):
        _model(ModularDynamics(), layout=StateLayout((("x", 3),)))
    with pytest.raises(UserError, match="prev_action\\[2\\] but actions have 3"):
        _model(MLPDynamics(), actions=3)


@pytest.mark.parametrize("plugin", [MLPDynamics(), ModularDynamics()], ids=["mlp", "modular"])
def test_fused_inference_matches_the_network_and_follows_training(plugin):
    model = _model(plugin)
    _randomise_normalizers(model)
    state, action = _batch(n=200)
    action = action.clamp(-1, 1)

    def reference():
        model.net.eval()
        with torch.no_grad():
            delta = model.net.delta_norm.denormalize(model.net(state, action))
        return model.compose(state, action, delta)

    # train BatchNorm statistics away from their initial values first
    model.net.train()
    with torch.no_grad():
        for _ in range(3):
            model.net(state * 2 + 1, action)
    assert torch.allclose(model.predict(state, action), reference(), atol=1e-5)
    fast = model.inference_net()
    assert not any(isinstance(m, torch.nn.BatchNorm1d) for m in fast.modules())
    # a gradient step changes the weights: predict must use them, not a stale copy
    opt = torch.optim.SGD(model.net.parameters(), lr=0.1)
    model.net.train()
    loss = model.loss(state, action, state + 0.5)
    loss.backward()
    opt.step()
    assert model.inference_net() is not fast
    assert torch.allclose(model.predict(state, action), reference(), atol=1e-5)


def test_quaternion_deltas_ignore_sign_flips():
    model = _model(MLPDynamics())
    q = TINY_LAYOUT.slice("object_quat")
    state, _ = _batch(n=8)
    state[:, q] = torch.nn.functional.normalize(state[:, q], dim=1)
    nxt = state.clone()
    nxt[:, q] = torch.nn.functional.normalize(state[:, q] + 0.01, dim=1)
    flipped = nxt.clone()
    flipped[:4, q] *= -1  # the same rotations
    assert torch.allclose(model.deltas(state, flipped), model.deltas(state, nxt))
    assert model.deltas(state, flipped)[:, model.parts.pred_slice("object_quat")].abs().max() < 0.05
