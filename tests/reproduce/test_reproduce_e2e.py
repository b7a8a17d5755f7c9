"""``lookahead reproduce --profile tiny`` end to end on the PyBullet hand (cube, full):
every stage runs, a second invocation skips every stage, a changed fit-dynamics budget
reruns fit-dynamics and the stages after it; then the study's runs are shipped and
``plan-eval`` runs on them with no artifact flag."""

from __future__ import annotations

import json

import pytest
import torch
from typer.testing import CliRunner

from lookahead_cli.artifacts import load_dynamics_run, load_policy_run
from lookahead_cli.artifacts_ship import ship
from lookahead_cli.cli import app

STAGES = ["cube-full/train-policy", "cube-full/fit-dynamics", "cube-full/plan-eval",
          "cube-full/generalize-density", "cube-full/benchmark-cost"]


def reproduce(root, *extra: str) -> dict:
    result = CliRunner().invoke(app, ["reproduce", "--profile", "tiny", "--objects", "cube",
                                      "--actuations", "full", "--run-dir", str(root),
                                      *extra, "--json"])
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout.strip().splitlines()[-1])


def actions(report: dict) -> dict[str, str]:
    return {s["id"]: s["action"] for s in report["stages"]}


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    root = tmp_path_factory.mktemp("study") / "tiny"
    return root, reproduce(root)


def test_every_stage_runs_then_skips_then_reruns_downstream(study):
    root, first = study
    assert [s["id"] for s in first["stages"]] == STAGES
    assert set(actions(first).values()) == {"ran"} and first["ran"] == 5
    for sid in STAGES:
        state = json.loads((root / sid / "stage.json").read_text())
        assert state["status"] == "done" and len(state["fingerprint"]) == 64
        manifest = json.loads((root / sid / "manifest.json").read_text())
        assert manifest["status"] == "finished"
        assert (root / sid / "stage.yaml").is_file()
    # the stages read what the earlier ones wrote
    fit = json.loads((root / "cube-full/fit-dynamics/stage.json").read_text())
    assert fit["inputs"]["dataset"]["path"].endswith("train-policy/transitions.h5")
    pe = json.loads((root / "cube-full/plan-eval/report.json").read_text())
    assert [r["method"] for r in pe["rows"]] == ["ppo", "ppo-mpc"]
    assert pe["settings"]["trajectories"] == 8 and pe["settings"]["max_episode_steps"] == 8
    # the study report: every table, the paper's numbers, the commands
    keys = [s["key"] for s in first["sections"]]
    assert keys == ["policy_full", "dynamics_full", "plan_eval_full", "density_cube_full",
                    "runtime_full", "cost_cube_full"]
    by_key = {s["key"]: s for s in first["sections"]}
    assert by_key["plan_eval_full"]["paper_table"] == "result_best"
    cube_ppo = [r for r in by_key["plan_eval_full"]["rows"] if r["method"] == "ppo"][0]
    assert cube_ppo["paper"]["average_reward"] == pytest.approx(8.2787)
    assert cube_ppo["ours"]["average_reward"] == pe["rows"][0]["average_reward"]
    densities = [r["density"] for r in by_key["density_cube_full"]["rows"]]
    assert densities == [1.0, 1.0, 4.0, 4.0]
    assert by_key["dynamics_full"]["rows"][0]["paper"]["test"] == pytest.approx(0.1415)
    assert all(c.startswith("lookahead ") for s in first["sections"] for c in s["commands"])
    md = (root / "report.md").read_text()
    for text in ("`train_final`", "`dynmodel_modular`", "`result_best`", "`weight_cube`",
                 "`runtime-success`", "9.344 ± 0.104", "lookahead fit-dynamics --dataset"):
        assert text in md, text
    assert json.loads((root / "report.json").read_text())["ran"] == 5

    second = reproduce(root, "--ship", "--ship-to", str(root.parent / "shipped"))
    assert set(actions(second).values()) == {"skipped"} and second["skipped"] == 5
    [shipped] = second["shipped"]
    assert shipped["dir"] == str(root.parent / "shipped" / "cube-full")
    assert (root.parent / "shipped/cube-full/dynamics/model/model.safetensors").is_file()
    assert [s["fingerprint"] for s in second["stages"]] == \
        [s["fingerprint"] for s in first["stages"]]

    third = reproduce(root, "--set", "fit.epochs=2")
    assert actions(third) == {STAGES[0]: "skipped", **{s: "ran" for s in STAGES[1:]}}
    reasons = {s["id"]: s["reason"] for s in third["stages"]}
    assert "dynamics.options.max_epochs" in reasons["cube-full/fit-dynamics"]
    assert "upstream cube-full/fit-dynamics" in reasons["cube-full/plan-eval"]
    fit_report = json.loads((root / "cube-full/fit-dynamics/report.json").read_text())
    assert fit_report["options"]["max_epochs"] == 2

    # more training steps: train-policy continues from its checkpoint, and fit-dynamics
    # reads both sessions' transitions, merged
    fourth = reproduce(root, "--set", "fit.epochs=2", "--set", "train.steps=96")
    assert actions(fourth) == {STAGES[0]: "resumed", **{s: "ran" for s in STAGES[1:]}}
    train = json.loads((root / "cube-full/train-policy/report.json").read_text())
    assert train["steps"] == 96 and train["start_step"] == 64
    fit = json.loads((root / "cube-full/fit-dynamics/stage.json").read_text())
    assert fit["inputs"]["dataset"]["path"].endswith("train-policy/transitions-merged.h5")
    fit_report = json.loads((root / "cube-full/fit-dynamics/report.json").read_text())
    assert fit_report["dataset"]["num_transitions"] == 96


def test_ship_and_plan_eval_from_shipped_artifacts(study, tmp_path, monkeypatch):
    root, _ = study
    shipped = tmp_path / "pretrained"
    out = ship(root / "cube-full/train-policy", root / "cube-full/fit-dynamics", shipped)
    art = shipped / "cube-full"
    assert out["dir"] == str(art) and (out["object"], out["actuation"]) == ("cube", "full")
    names = {str(p.relative_to(art)) for p in art.rglob("*") if p.is_file()}
    assert {"policy/config.yaml", "policy/manifest.json", "policy/report.json",
            "policy/policy/model.safetensors", "dynamics/model/model.safetensors",
            "dynamics/config.yaml", "dynamics/manifest.json"} <= names
    assert not any(n.split("/")[1] in ("checkpoints", "tensorboard") or n.endswith(".h5")
                   for n in names)
    assert out["size_bytes"] < 2 * 2**20
    manifest = json.loads((art / "policy/manifest.json").read_text())
    assert manifest["seed"] == 0 and manifest["command"] == "train-policy"
    info = manifest["shipped"]
    assert info["command_line"].startswith("lookahead train-policy --config")
    trained = json.loads((root / "cube-full/train-policy/report.json").read_text())
    assert info["metrics"]["steps"] == trained["steps"] > 0
    assert set(info["files"]) == {n[len("policy/"):] for n in names if n.startswith("policy/")
                                  and n != "policy/manifest.json"}
    dyn = json.loads((art / "dynamics/manifest.json").read_text())["shipped"]
    assert dyn["metrics"]["test_rmse"] > 0 and "joint_pos" in dyn["metrics"]["test_mae"]
    # the shipped copies load like the runs and give the same predictions
    cpu = torch.device("cpu")
    a = load_dynamics_run(art / "dynamics", cpu).model
    b = load_dynamics_run(root / "cube-full/fit-dynamics", cpu).model
    s, u = torch.randn(3, 61), torch.rand(3, 17) * 2 - 1
    assert torch.equal(a.predict(s, u), b.predict(s, u))
    assert load_policy_run(art / "policy", cpu).sim.options["object"] == "cube"

    # the shell entry point: shipping again replaces the copy; a non-run is one line
    import typer

    from lookahead_cli.commands.ship import main

    cli = typer.Typer()
    cli.command()(main)
    again = CliRunner().invoke(cli, [str(root / "cube-full/train-policy"),
                                     str(root / "cube-full/fit-dynamics"), "--to", str(shipped)])
    assert again.exit_code == 0, again.output
    assert json.loads(again.stdout)["dir"] == str(art)
    assert sorted(p.name for p in shipped.iterdir()) == ["cube-full"]  # no leftovers
    bad = CliRunner().invoke(cli, [str(tmp_path), str(root / "cube-full/fit-dynamics"),
                                   "--to", str(shipped)])
    assert bad.exit_code == 2 and "is not a train-policy run" in bad.stderr
    assert len([ln for ln in bad.stderr.splitlines() if ln.strip()]) == 1

    # the main job: no artifact flag, the shipped artifacts under $LOOKAHEAD_PRETRAINED
    monkeypatch.setenv("LOOKAHEAD_PRETRAINED", str(shipped))
    monkeypatch.chdir(tmp_path)
    result = CliRunner().invoke(app, ["plan-eval", "--object", "cube", "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert [r["method"] for r in report["rows"]] == ["ppo", "ppo-mpc"]
    assert report["settings"]["episodes"] == 8  # the shipped-artifact default
    assert report["settings"]["trajectories"] == 1024
    assert all(r["episodes"] == 8 for r in report["rows"])
    assert report["policy_run"] == str(art / "policy")
    assert "shipped artifacts" in result.stderr
    result = CliRunner().invoke(app, ["plan-eval", "--object", "egg"])
    assert result.exit_code == 2
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and str(shipped / "egg-full" / "policy") in lines[0]
    assert "lookahead reproduce" in lines[0]


def test_collect_under_actuation_and_cross_object_guiding(tmp_path):
    root = tmp_path / "two"
    result = CliRunner().invoke(app, [
        "reproduce", "--profile", "tiny", "--objects", "cube,egg", "--actuations", "under",
        "--set", "dataset.source=collect", "--set", "dataset.transitions=32",
        "--set", "generalize.density=[]", "--set", "cost.enabled=false",
        "--run-dir", str(root), "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert [s["id"] for s in report["stages"]] == [
        f"{o}-under/{n}" for o in ("cube", "egg")
        for n in ("train-policy", "collect", "fit-dynamics", "plan-eval")
    ] + ["cube-under/guide-egg"]
    assert {s["action"] for s in report["stages"]} == {"ran"}
    fit = json.loads((root / "egg-under/fit-dynamics/stage.json").read_text())
    assert fit["inputs"]["dataset"]["path"] == str(root / "egg-under/collect/transitions.h5")
    assert not (root / "egg-under/train-policy/transitions.h5").exists()
    collect = json.loads((root / "egg-under/collect/report.json").read_text())
    assert collect["transitions"] == 32 and collect["policy"] == "policy-run"
    sections = {s["key"]: s for s in report["sections"]}
    assert sections["policy_under"]["paper_table"] == "train_tendon"
    assert sections["dynamics_under"]["paper_table"] == "dynmodel_tendon"
    assert sections["plan_eval_under"]["paper_table"] == "underactuated"
    guide = sections["guide_under"]["rows"]
    assert [(r["object"], r["method"]) for r in guide] == [("egg", "ppo-mpc"), ("egg", "ppo")]
    cells = list((root / "cube-under/guide-egg/cells").glob("*.json"))
    config = json.loads(cells[0].read_text())["config"]
    assert config["policy_run"] == str((root / "cube-under/train-policy").resolve())
    assert config["dynamics_run"] == str((root / "egg-under/fit-dynamics").resolve())
    assert config["sim"]["options"]["object"] == "egg"
    assert config["sim"]["options"]["actuation"] == "under"
