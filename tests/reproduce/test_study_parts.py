"""The parts of ``reproduce`` that need no simulation: profiles, the stage plan,
fingerprints, the hash cache, metric thinning, dry runs and one-line errors."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from lookahead_cli.artifacts_ship import thin_metrics
from lookahead_cli.cli import app
from lookahead_cli.config import read_yaml
from lookahead_cli.errors import UserError
from lookahead_cli.reproduce import paper
from lookahead_cli.reproduce.plan import plan_study, training_dataset
from lookahead_cli.reproduce.profile import PROFILES_DIR, StudyProfile, profile_path
from lookahead_cli.reproduce.stages import HashCache, changed, diff_paths, fingerprint


def profile(name: str, **over) -> StudyProfile:
    return StudyProfile.model_validate({**read_yaml(profile_path(name)), **over})


def test_shipped_profiles_validate_and_keep_their_budgets():
    assert sorted(p.stem for p in PROFILES_DIR.glob("*.yaml")) == ["cpu", "paper", "tiny"]
    tiny, cpu, pap = profile("tiny"), profile("cpu"), profile("paper")
    assert tiny.train.steps == 64 and tiny.sim.options["task"]["max_episode_steps"] == 8
    assert cpu.generalize.density == [0.5, 1, 2, 4, 8, 16, 32]  # the grid 0.5..32
    assert pap.train.num_envs == paper.PAPER_ENVS == 8192
    assert pap.train.steps == paper.PAPER_SAMPLES == 409_600_000
    assert "GPU simulator" in pap.warning and cpu.warning is None
    assert pap.objects == ["cube", "egg", "parallelepiped"] and pap.actuations == ["full", "under"]
    assert (pap.fit.full.name, pap.fit.under.name) == ("modular", "mlp")
    # every field of every stage model is described
    for model in (StudyProfile, *(type(getattr(cpu, f)) for f in
                                  ("sim", "train", "dataset", "fit", "evaluate",
                                   "generalize", "cost"))):
        for name, info in model.model_fields.items():
            assert info.description, f"{model.__name__}.{name}"


def test_profile_errors_are_one_line():
    with pytest.raises(UserError, match="no such profile.*known: cpu, paper, tiny"):
        profile_path("huge")
    with pytest.raises(UserError, match="file not found"):
        profile_path("nowhere.yaml")
    with pytest.raises(UserError, match="unknown name 'ball'"):
        profile("tiny", objects="cube,ball")


def test_plan_orders_stages_and_wires_their_inputs(tmp_path):
    cfg = profile("tiny", objects=["cube", "egg"], actuations=["full", "under"],
                  dataset={"source": "collect", "transitions": 32})
    stages = plan_study(cfg, tmp_path)
    ids = [s.id for s in stages]
    per = ["train-policy", "collect", "fit-dynamics", "plan-eval"]
    assert ids == ([f"cube-full/{n}" for n in per] + ["cube-full/generalize-density",
                                                      "cube-full/benchmark-cost"]
                   + [f"egg-full/{n}" for n in per] + ["egg-full/benchmark-cost",
                                                       "cube-full/guide-egg"]
                   + [f"cube-under/{n}" for n in per] + ["cube-under/generalize-density",
                                                         "cube-under/benchmark-cost"]
                   + [f"egg-under/{n}" for n in per] + ["egg-under/benchmark-cost",
                                                        "cube-under/guide-egg"])
    by_id = {s.id: s for s in stages}
    guide = by_id["cube-full/guide-egg"]
    assert guide.upstream == ["cube-full/train-policy", "egg-full/fit-dynamics"]
    assert guide.inputs["policy"].hashed == tmp_path / "cube-full/train-policy/policy"
    assert guide.inputs["dynamics"].path == tmp_path / "egg-full/fit-dynamics"
    assert guide.config["object"] == ["egg"] and guide.config["policy_object"] == "cube"
    fit = by_id["egg-under/fit-dynamics"]
    assert fit.upstream == ["egg-under/collect"] and fit.config["dynamics"]["name"] == "mlp"
    assert fit.config["dynamics"]["options"]["max_epochs"] == 1
    train = by_id["egg-under/train-policy"]
    assert train.config["sim"]["options"]["actuation"] == "under"
    assert train.config["keep_transitions"] is False  # collect makes the dataset
    # every stage's config resolves against its command's model
    for stage in stages:
        resolved = stage.resolved()
        assert resolved["seed"] == 0
        for inp in stage.inputs.values():
            assert inp.key not in resolved
    cmd = by_id["cube-full/benchmark-cost"].command_line()
    assert cmd.startswith("lookahead benchmark cost --policy-run ")
    assert "--config" in cmd and cmd.endswith(str(tmp_path / "cube-full/benchmark-cost"))


def test_bad_stage_values_are_refused_with_the_stage(tmp_path):
    cfg = profile("tiny", evaluate={"trajectories": 2, "elites": 4})
    stage = [s for s in plan_study(cfg, tmp_path) if s.id == "cube-full/plan-eval"][0]
    with pytest.raises(UserError, match="cube-full/plan-eval: .*elites"):
        stage.resolved()


def test_fingerprint_and_what_changed():
    cfg = {"seed": 0, "dynamics": {"name": "mlp", "options": {"max_epochs": 1}}}
    a = fingerprint("fit-dynamics", cfg, {"dataset": "d1"}, {"x/train-policy": "f1"})
    assert a == fingerprint("fit-dynamics", json.loads(json.dumps(cfg)), {"dataset": "d1"},
                            {"x/train-policy": "f1"})
    other = {"seed": 0, "dynamics": {"name": "mlp", "options": {"max_epochs": 2}}}
    assert a != fingerprint("fit-dynamics", other, {"dataset": "d1"}, {"x/train-policy": "f1"})
    assert a != fingerprint("fit-dynamics", cfg, {"dataset": "d2"}, {"x/train-policy": "f1"})
    assert a != fingerprint("fit-dynamics", cfg, {"dataset": "d1"}, {"x/train-policy": "f2"})
    assert diff_paths(cfg, other) == ["dynamics.options.max_epochs"]
    old = {"config": cfg, "inputs": {"dataset": {"sha256": "d1"}}, "upstream": {"u": "1"}}
    assert changed(old, other, {"dataset": "d2"}, {"u": "1"}) == \
        "config dynamics.options.max_epochs; input dataset"


def test_hash_cache_rehashes_only_changed_files(tmp_path, monkeypatch):
    from lookahead_cli.reproduce import stages

    d = tmp_path / "policy"
    d.mkdir()
    (d / "w.bin").write_bytes(b"one")
    cache = HashCache(tmp_path / "hashes.json")
    first = cache.digest(d)
    calls = []
    real = stages.sha256_of
    monkeypatch.setattr(stages, "sha256_of", lambda p: calls.append(p) or real(p))
    again = HashCache(tmp_path / "hashes.json")  # read back from disk
    assert again.digest(d) == first and calls == []
    (d / "w.bin").write_bytes(b"two!")
    assert again.digest(d) != first and len(calls) == 1


def test_training_dataset_merges_the_sessions_of_a_resumed_run(tmp_path):
    from lookahead_cli.data.synthetic import TINY_LAYOUT, LinearSystem, write_linear_dataset

    run = tmp_path / "train"
    run.mkdir()
    assert training_dataset(run, make=True) == run / "transitions.h5"
    system = LinearSystem.random(TINY_LAYOUT, 2, seed=0)
    write_linear_dataset(run / "transitions.h5", system, steps=6, num_envs=2)
    write_linear_dataset(run / "transitions-000000000012.h5", system, steps=4, num_envs=2,
                         seed=1)
    assert training_dataset(run, make=False) == run / "transitions-merged.h5"
    merged = training_dataset(run, make=True)
    from lookahead_cli.data.reader import TransitionDataset

    with TransitionDataset(merged) as ds:
        assert ds.num_transitions == 20


def test_thin_metrics_keeps_first_last_and_spacing(tmp_path):
    path = tmp_path / "metrics.jsonl"
    path.write_text("".join(json.dumps({"step": i}) + "\n" for i in range(1000)))
    rows = [json.loads(x)["step"] for x in thin_metrics(path, 50).splitlines()]
    assert len(rows) == 50 and rows[0] == 0 and rows[-1] == 999
    assert rows == sorted(rows)
    path.write_text('{"step": 1}\n')
    assert thin_metrics(path, 50) == '{"step": 1}\n'


def one_line(result, code: int = 2) -> str:
    assert result.exit_code == code, result.output
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, result.stderr
    return lines[0]


def test_dry_run_plans_the_paper_study_and_warns(tmp_path):
    root = tmp_path / "p"
    result = CliRunner().invoke(app, ["reproduce", "--profile", "paper", "--run-dir",
                                      str(root), "--dry-run", "--json"])
    assert result.exit_code == 0, result.output
    assert "warning: the paper profile trains on 8192 environments" in result.stderr
    report = json.loads(result.stdout.strip().splitlines()[-1])
    # per actuation: cube 5 stages (with the density sweep), egg and parallelepiped 4
    # each, and 2 guide stages
    assert len(report["stages"]) == 2 * (5 + 4 + 4 + 2)
    assert report["stages"][0]["id"] == "cube-full/train-policy"
    for stage in report["stages"]:  # only the trainings have all their inputs
        want = "would run" if stage["command"] == "train-policy" else "waits"
        assert stage["action"] == want, stage
    assert not root.exists()  # a dry run writes nothing


def test_one_line_errors(tmp_path):
    runner = CliRunner()
    line = one_line(runner.invoke(app, ["reproduce", "--profile", "huge"]))
    assert "--profile 'huge': no such profile" in line
    line = one_line(runner.invoke(app, ["reproduce", "--profile", "tiny", "--objects",
                                        "cube,ball", "--dry-run"]))
    assert "unknown name 'ball'" in line
    line = one_line(runner.invoke(app, ["reproduce", "--profile", "tiny", "--set",
                                        "fit.epochz=2", "--dry-run"]))
    assert "fit.epochz" in line
    line = one_line(runner.invoke(app, ["reproduce", "--profile", "tiny", "--set",
                                        "evaluate.elites=64", "--dry-run"]))
    assert line.startswith("error: cube-full/plan-eval:") and "elites" in line
    blocked = tmp_path / "s" / "cube-full" / "train-policy"
    blocked.mkdir(parents=True)
    (blocked / "mine.txt").write_text("not a stage")
    line = one_line(runner.invoke(app, ["reproduce", "--profile", "tiny", "--run-dir",
                                        str(tmp_path / "s")]))
    assert "no reproduce stage wrote" in line and (blocked / "mine.txt").exists()


def test_help_lists_the_options_without_typer_defaults():
    result = CliRunner().invoke(app, ["reproduce", "--help"], terminal_width=200)
    assert result.exit_code == 0
    for opt in ("--profile", "--objects", "--actuations", "--ship", "--ship-to", "--dry-run",
                "--config", "--set", "--run-dir", "--seed", "--device", "--json", "--debug"):
        assert opt in result.output, opt
    assert "[default" not in result.output
    assert "reproduce" in CliRunner().invoke(app, ["--help"]).output


def test_shipped_pngs_get_a_palette_and_stay_the_same_picture():
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from PIL import Image

    from lookahead_cli.artifacts_ship import PNG_COLOURS, slim_png

    fig, ax = plt.subplots(figsize=(4, 3), dpi=100)
    x = np.linspace(0, 10, 500)
    ax.plot(x, np.sin(x))
    ax.plot(x, np.cos(x))
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    original = buf.getvalue()
    slim = slim_png(original)
    assert len(slim) < len(original)
    with Image.open(io.BytesIO(original)) as a, Image.open(io.BytesIO(slim)) as b:
        assert a.size == b.size and b.mode == "P"
        assert len(b.getcolors(maxcolors=256)) <= PNG_COLOURS
        diff = np.abs(np.asarray(a.convert("RGB"), dtype=int)
                      - np.asarray(b.convert("RGB"), dtype=int))
    assert diff.mean() < 3  # the same picture, up to palette rounding
    assert slim_png(b"not a png") == b"not a png"


def test_learner_threads_default_to_train_policys_own(tmp_path):
    def train_stage(**train):
        cfg = profile("tiny", train={**profile("tiny").train.model_dump(), **train})
        return [s for s in plan_study(cfg, tmp_path) if s.id == "cube-full/train-policy"][0]

    assert train_stage(torch_threads=None).resolved()["torch_threads"] == 1
    assert train_stage(torch_threads=2).resolved()["torch_threads"] == 2
    assert profile("cpu").train.torch_threads == 1
