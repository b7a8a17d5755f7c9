"""The artifacts shipped in ``examples/pretrained``: complete, intact, loadable, small."""

from __future__ import annotations

import json

import pytest

from lookahead_cli.artifacts import SOURCE_PRETRAINED
from lookahead_cli.artifacts_ship import check_shipped
from lookahead_cli.runs import sha256_of

OBJECTS = ("cube", "egg", "parallelepiped")
ACTUATIONS = ("full", "under")
PAIRS = [f"{o}-{a}" for o in OBJECTS for a in ACTUATIONS]
#: The issue asks for "a few MB in all".
MAX_TOTAL_BYTES = 8 * 1024 * 1024


@pytest.mark.parametrize("name", PAIRS)
def test_every_object_and_actuation_is_shipped_and_loads(name):
    path = SOURCE_PRETRAINED / name
    assert (path / "policy").is_dir() and (path / "dynamics").is_dir(), name
    check_shipped(path)  # loads both and checks they fit the policy's task


@pytest.mark.parametrize("name", PAIRS)
def test_shipped_files_match_their_manifest(name):
    for role in ("policy", "dynamics"):
        run = SOURCE_PRETRAINED / name / role
        manifest = json.loads((run / "manifest.json").read_text())
        shipped = manifest["shipped"]
        assert shipped["command_line"].startswith("lookahead ")
        obj, act = name.split("-")
        config = (run / "config.yaml").read_text()
        if role == "policy":
            assert f"object: {obj}" in config and f"actuation: {act}" in config
        files = shipped["files"]
        on_disk = {str(p.relative_to(run)) for p in run.rglob("*")
                   if p.is_file() and p.name != "manifest.json"}
        assert set(files) == on_disk, f"{name}/{role}"
        for rel, digest in files.items():
            assert sha256_of(run / rel) == digest, f"{name}/{role}/{rel}"


def test_shipped_artifacts_stay_small():
    total = sum(p.stat().st_size for p in SOURCE_PRETRAINED.rglob("*") if p.is_file())
    assert total < MAX_TOTAL_BYTES, f"{total / 2**20:.1f} MiB"


TRAINING_RUNS = sorted(p for p in (SOURCE_PRETRAINED.parent / "training").iterdir()
                       if p.is_dir())


@pytest.mark.parametrize("run", TRAINING_RUNS, ids=lambda p: p.name)
def test_shipped_training_runs_can_be_resumed(run):
    # what `train-policy --resume` reads before it trains: the run's own config (valid
    # with today's options) and a checkpoint with its step and the policy it continues
    import torch
    from lookahead_ppo.checkpoint import read_policy

    from lookahead_cli import training
    from lookahead_cli.stages.base import Layers
    from lookahead_cli.stages.train import resolve

    cfg = resolve(Layers([], [], {}), resume=run)
    assert cfg.steps >= 30_000_000
    # goals from the curriculum, or the paper's own (uniform over all orientations)
    assert cfg.curriculum.enabled or cfg.sim.options["task"]["goal_mode"] == "any"
    ckpt = training.find_resume_checkpoint(run)
    assert ckpt.name == "last" and training.checkpoint_step(ckpt) > 1_000_000
    assert (run / "metrics.jsonl").stat().st_size > 0
    read_policy(ckpt, torch.device("cpu"))


@pytest.mark.parametrize(("name", "at_least"), [("cube-full", 2), ("cube-under", 1)])
def test_the_shipped_cube_policies_turn_the_cube_to_yaw_goals(name, at_least):
    # the behaviour the re-shipped cube policies are for (docs/results.md §11, fourth
    # and fifth sessions: about 2 and 1 yaw goals per episode over 32-64 episodes); 4
    # episodes of the deterministic policy on PyBullet should reach some
    import torch

    from lookahead_cli import checks, registry
    from lookahead_cli.artifacts import read_run_config
    from lookahead_cli.config import SimulatorChoice, load_choice
    from lookahead_cli.evaluation import PolicyController, evaluate

    run = SOURCE_PRETRAINED / name / "policy"
    saved = read_run_config(run)
    sim = SimulatorChoice.model_validate(saved["sim"])
    sim.options["task"] = {**sim.options.get("task", {}), "goal_mode": "vertical"}
    _entry, factory, options = load_choice(sim, "sim")
    policy = registry.load("policy", saved["policy"]["name"]).load(run / "policy",
                                                                  torch.device("cpu"))
    controller = PolicyController(factory.make_task(options), policy, True, "ppo")
    with checks.make_env(factory, options, 4, 0) as env:
        episodes = evaluate(env, controller, 4, 0, torch.device("cpu"))
    reached = [e.successes for e in episodes]
    assert sum(reached) >= at_least, reached
