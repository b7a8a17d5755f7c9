"""The built-in plugins offer the optional capabilities the core relies on, declared in
the contracts and found by ``isinstance`` (through the checking wrappers too)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from lookahead_cli import checks, registry
from lookahead_cli.artifacts import load_dynamics_run, load_policy_run
from lookahead_cli.contracts import (
    Discounted,
    EpochBudget,
    OnDevice,
    ParameterCount,
    RawStepRate,
    TrainingOutcome,
    WorkerProcesses,
)
from lookahead_cli.planning.plugin import LookaheadOptions, resolve_gamma

CUBE = Path(__file__).resolve().parents[2] / "examples" / "pretrained" / "cube-full"


def test_the_ppo_policy_and_the_mlp_model_declare_what_the_core_reads():
    cpu = torch.device("cpu")
    policy = load_policy_run(CUBE / "policy", cpu).policy  # a checked policy
    assert isinstance(policy, checks.CheckedPolicy)
    for capability in (Discounted, TrainingOutcome, OnDevice, ParameterCount):
        assert isinstance(policy, capability), capability.__name__
    assert policy.gamma == 0.99 and policy.status is None
    assert resolve_gamma(LookaheadOptions(), policy) == policy.gamma
    model = load_dynamics_run(CUBE / "dynamics", cpu).model
    assert isinstance(model, OnDevice) and isinstance(model, ParameterCount)
    assert model.num_parameters() > 0 and model.device == cpu
    assert not isinstance(model, Discounted)
    mlp = registry.load("dynamics", "mlp")
    assert isinstance(mlp.Options(), EpochBudget)


def test_the_pybullet_simulator_times_raw_steps_and_names_its_workers():
    factory = registry.load("simulator", "pybullet")
    assert isinstance(factory, RawStepRate)
    options = factory.Options(num_workers=2)
    with checks.make_env(factory, options, 2, 0) as env:
        assert isinstance(env, WorkerProcesses)
        pids = env.worker_pids
        assert len(pids) == 2 and all(isinstance(p, int) for p in pids)
    task = factory.make_task(options)
    actions = np.zeros((2, 1, task.action_size), np.float32)
    assert factory.raw_steps_per_s(options, 1, actions) > 0
