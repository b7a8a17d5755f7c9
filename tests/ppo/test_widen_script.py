"""examples/tools/widen_policy.py: a shipped 17-joint policy carried onto the hand with
wrist adduction actuated, then trained on from there with ``--init-from``."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from typer.testing import CliRunner

from lookahead_cli.cli import app

ROOT = Path(__file__).resolve().parents[2]
RUN = ROOT / "examples" / "training" / "cube-roll-mujoco"
runner = CliRunner()

TINY = ["--sim", "mujoco", "--steps", "64", "--num-envs", "2",
        "--set", "policy.options.horizon_length=16", "--set", "policy.options.num_minibatches=1",
        "--set", "policy.options.mini_epochs=1", "--set", "curriculum.enabled=false"]


def test_a_widened_policy_warm_starts_the_18_joint_hand(tmp_path):
    out = subprocess.run([sys.executable, str(ROOT / "examples" / "tools" / "widen_policy.py"),
                          str(RUN), "--set", "wrist_adduction=true", "--out",
                          str(tmp_path / "wide")], cwd=ROOT, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    layout = json.loads((tmp_path / "wide" / "layout.json").read_text())
    assert layout["action_size"] == 18
    config = ["--config", str(RUN / "config.yaml"), "--set", "sim.options.wrist_adduction=true"]
    refused = runner.invoke(app, ["train-policy", *config, *TINY, "--init-from", str(RUN),
                                  "--run-dir", str(tmp_path / "refused")])
    assert refused.exit_code != 0 and "layout" in refused.output
    result = runner.invoke(app, ["train-policy", *config, *TINY, "--init-from",
                                 str(tmp_path / "wide"), "--run-dir", str(tmp_path / "run")])
    assert result.exit_code == 0, result.output
    trained = json.loads((tmp_path / "run" / "layout.json").read_text())
    assert trained["action_size"] == 18


def test_widening_onto_a_task_that_loses_entries_is_one_line(tmp_path):
    out = subprocess.run([sys.executable, str(ROOT / "examples" / "tools" / "widen_policy.py"),
                          str(RUN), "--set", "task.include_angular_velocity=false", "--out",
                          str(tmp_path / "w")], cwd=ROOT, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 2
    assert "object_angvel[3] is missing" in out.stderr and "Traceback" not in out.stderr


def test_a_missing_run_or_a_wrong_option_is_one_line(tmp_path):
    script = str(ROOT / "examples" / "tools" / "widen_policy.py")
    for args, expected in (([str(tmp_path / "nowhere")], "run directory not found"),
                           ([str(RUN), "--set", "bogus=1"], "bogus")):
        out = subprocess.run([sys.executable, script, *args, "--out", str(tmp_path / "w")],
                             cwd=ROOT, capture_output=True, text=True, timeout=300)
        assert out.returncode == 2 and expected in out.stderr
        assert "Traceback" not in out.stderr


def test_a_wider_network_warm_starts_from_the_written_config(tmp_path):
    script = str(ROOT / "examples" / "tools" / "widen_policy.py")
    out = subprocess.run([sys.executable, script, str(RUN), "--policy-set",
                          "trunk_units=[512,256,128]", "--out", str(tmp_path / "wide")],
                         cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    config = ["--config", str(tmp_path / "wide" / "config.yaml")]
    result = runner.invoke(app, ["train-policy", *config, *TINY, "--init-from",
                                 str(tmp_path / "wide"), "--run-dir", str(tmp_path / "run")])
    assert result.exit_code == 0, result.output
    refused = runner.invoke(app, ["train-policy", "--config", str(RUN / "config.yaml"), *TINY,
                                  "--init-from", str(tmp_path / "wide"),
                                  "--run-dir", str(tmp_path / "refused")])
    assert refused.exit_code != 0 and "network sizes" in refused.output
    bad = subprocess.run([sys.executable, script, str(RUN), "--policy-set", "gamma=0.9",
                          "--out", str(tmp_path / "w")], cwd=ROOT, capture_output=True,
                         text=True, timeout=300)
    assert bad.returncode == 2 and "only trunk_units" in bad.stderr


def test_a_fixed_joint_narrows_the_policy_and_a_round_trip_changes_nothing(tmp_path):
    import torch
    from lookahead_ppo import checkpoint as ckpt
    script = str(ROOT / "examples" / "tools" / "widen_policy.py")
    for source, sets, name in ((RUN, "wrist_adduction=true", "wide"),
                               (tmp_path / "wide", "wrist_adduction=false", "back")):
        if name == "back":  # the widened directory as a run: its policy as a checkpoint
            (tmp_path / "wide" / "checkpoints").mkdir()
            (tmp_path / "wide" / "checkpoints" / "last").symlink_to(tmp_path / "wide" / "policy")
        out = subprocess.run([sys.executable, script, str(source), "--set", sets,
                              "--out", str(tmp_path / name)], cwd=ROOT, capture_output=True,
                             text=True, timeout=300)
        assert out.returncode == 0, out.stderr[-2000:]
    assert json.loads((tmp_path / "back" / "layout.json").read_text())["action_size"] == 17
    a, _, _ = ckpt.read_policy(RUN / "checkpoints" / "last", torch.device("cpu"))
    b, _, _ = ckpt.read_policy(tmp_path / "back" / "policy", torch.device("cpu"))
    x = 2.0 * torch.randn(32, a.obs_size)
    with torch.no_grad():
        for u, v in zip(a(a.normalize_obs(x)), b(b.normalize_obs(x))):
            torch.testing.assert_close(v, u, atol=1e-4, rtol=1e-4)
    result = runner.invoke(app, ["train-policy", "--config", str(RUN / "config.yaml"), *TINY,
                                 "--init-from", str(tmp_path / "back"),
                                 "--run-dir", str(tmp_path / "run")])
    assert result.exit_code == 0, result.output
