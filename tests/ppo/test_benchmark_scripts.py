"""The throughput benchmark scripts under examples/benchmarks run and print their JSON."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPTS = ROOT / "examples" / "benchmarks"


def _run(script: str, *args: str) -> list[dict]:
    out = subprocess.run([sys.executable, str(SCRIPTS / script), *args], cwd=ROOT,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    return [json.loads(line) for line in out.stdout.splitlines() if line.startswith("{")]


def _load_script(name: str):
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, SCRIPTS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module



def _refusal(script: str, *args: str) -> str:
    """Run a script expected to refuse its input; return its one-line complaint (stderr)."""
    out = subprocess.run([sys.executable, str(SCRIPTS / script), *args], cwd=ROOT,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    return out.stderr


def test_train_breakdown_times_the_runner_parts():
    *_, parts = _run("train_breakdown.py", "--sim", "gym", "--steps", "64", "--num-envs",
                     "2", "--set", "policy.options.trunk_units=[16,16]",
                     "--set", "policy.options.horizon_length=16")
    timed = parts["parts"]
    assert timed["update"]["calls"] == 64 // 32
    assert timed["act"]["calls"] == timed["step_wait"]["calls"] == 64 // 2
    assert timed["finish"]["seconds"] >= timed["step_wait"]["seconds"]


def test_worker_wakeup_reports_every_row():
    out = subprocess.run([sys.executable, str(SCRIPTS / "worker_wakeup.py"), "--steps", "3",
                          "--num-envs", "2", "--gap-ms", "0.1"], cwd=ROOT,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    report = json.loads(out.stdout)
    rows = {(r["worker_spin_ms"], r["between_steps"], r["actions"]) for r in report["rows"]}
    assert len(rows) == 8 and all(r["step_samples_per_s"] > 0 for r in report["rows"])


def test_oracle_speed_times_both_backends():
    *_, report = _run("oracle_speed.py", "--rows", "8")
    assert set(report) == {"pybullet", "mujoco"}
    assert all(r["ms_per_row"] > 0 for r in report.values())


def test_task_overhead_times_the_transition():
    *_, data = _run("task_overhead.py", "--sim", "pybullet", "--copies", "4",
                    "--calls", "20")
    assert data["copies"] == 4 and data["transition_cpu_us"] > 0


def test_turning_measures_a_shipped_policy():
    run = ROOT / "examples" / "training" / "cube-curriculum-d-mujoco"
    *_, data = _run("turning.py", str(run), "--num-envs", "2", "--steps", "6",
                    "--max-angle", "0.8")
    assert data["copies"] == 2 and data["max_angle"] == 0.8
    assert data["turn_rate"] > 0 and -1.0 <= data["directedness"] <= 1.0
    assert 0.0 <= data["mean_saturation"] <= 1.0 and data["mean_excess"] >= 0.0
    assert 0.0 <= data["near_goal_share"] <= 1.0
    assert -1.0 <= data["closing"] <= 1.0 and 0.0 <= data["tilt_share"] <= 1.0
    assert data["face_changes_per_window"] >= 0.0
    assert data["action_change"] > 0.0 and data["hold"] is False
    # this run's state has no object angular velocity to measure
    assert math.isnan(data["object_angular_speed"])


def test_turning_holds_the_first_action_still():
    run = ROOT / "examples" / "training" / "cube-uniform-batch8-mujoco"
    *_, data = _run("turning.py", str(run), "--num-envs", "2", "--steps", "4", "--hold",
                    "--set", "goal_mode=any")
    assert data["hold"] is True and data["action_change"] == 0.0
    assert data["object_angular_speed"] >= 0.0 and data["angular_velocity_change"] >= 0.0
    # a held action never changes sign; 18 actions and joints (wrist adduction last)
    assert data["action_sign_flips"] == [0.0] * 18
    assert len(data["joint_speed"]) == len(data["joint_position_std"]) == 18


def test_turning_tells_each_joints_motion():
    run = ROOT / "examples" / "training" / "cube-uniform-batch8-mujoco"
    *_, data = _run("turning.py", str(run), "--num-envs", "2", "--steps", "12",
                    "--set", "goal_mode=any")
    flips, speed, spread = (data[k] for k in ("action_sign_flips", "joint_speed",
                                              "joint_position_std"))
    assert all(0.0 <= f <= 1.0 for f in flips) and max(flips) > 0.0
    assert all(v >= 0.0 for v in speed) and max(speed) > 0.0
    assert all(d >= 0.0 for d in spread) and max(spread) > 0.0


def test_turning_tells_the_face_up_and_the_tilt_off_it():
    import torch

    from lookahead_cli.task import quat
    from lookahead_cli.task.curriculum import face_up

    x = torch.tensor([[1.0, 0.0, 0.0]], dtype=torch.float64).expand(4, 3)
    angles = torch.tensor([0.0, 0.2, math.pi / 2, math.pi], dtype=torch.float64)
    face, tilt = face_up(quat.from_axis_angle(x, angles))
    # resting (body z up), tilted 0.2 about x on the same face, rolled a quarter turn
    # (body y up), upside down (body z down)
    assert face.tolist() == [4, 4, 2, 5]
    assert torch.allclose(tilt, torch.tensor([0.0, 0.2, 0.0, 0.0], dtype=torch.float64),
                          atol=1e-6)



def test_tilt_axes_files_goals_by_the_way_the_object_tips():
    run = ROOT / "examples" / "training" / "cube-tilt-mujoco"
    *_, data = _run("tilt_axes.py", str(run), "--num-envs", "2", "--steps", "30",
                    "--max-angle", "0.8", "--min-angle", "0.4")
    assert data["stage"] == "roll" and len(data["sectors"]) == 8
    assert [r["heading_deg"] for r in data["sectors"]] == list(range(0, 360, 45))
    for r in data["sectors"]:
        assert r["goals"] == 0 or 0.0 <= r["reached_share"] <= 1.0


def test_tilt_axes_heading_of_turns_about_horizontal_axes():
    import torch

    from lookahead_cli.task import quat

    tilt_axes = _load_script("tilt_axes")
    current = quat.random_uniform(4, torch.Generator().manual_seed(0))
    headings = torch.tensor([0.0, math.pi / 2, math.pi, -math.pi / 4])
    axes = torch.stack([headings.cos(), headings.sin(), torch.zeros(4)], dim=1)
    # a positive turn about u and a negative one about -u tip the same way
    for sign in (1.0, -1.0):
        turn = quat.from_axis_angle(sign * axes, sign * torch.full((4,), 0.7))
        goal = quat.multiply(turn, current)
        got = tilt_axes.tip_heading(current, goal)
        assert torch.allclose(torch.cos(got - headings), torch.ones(4), atol=1e-5)
    assert tilt_axes.sector_of(headings).tolist() == [0, 2, 4, 7]


def test_the_turning_recipe_resolves_with_every_plugin_option_valid():
    from lookahead_cli.stages.base import Layers
    from lookahead_cli.stages.train import TrainPolicyConfig

    recipe = ROOT / "examples" / "cube-turning-mujoco.yaml"
    cfg = Layers([recipe]).resolve(TrainPolicyConfig).config
    assert cfg.sim.name == "mujoco" and cfg.curriculum.enabled
    assert cfg.curriculum.promote_at == 0.45 and cfg.num_envs == 32
    sim = cfg.sim.options if isinstance(cfg.sim.options, dict) else cfg.sim.options.model_dump()
    assert sim["task"]["progress_scale"] == 20.0 and sim["wrist_kv"] == 1.0
    assert sim["task"]["include_angular_velocity"] is True
    assert cfg.policy.options["bounds_loss_coef"] == 0.1


def test_turning_refuses_a_missing_run_in_one_line(tmp_path):
    assert "is not a train-policy run" in _refusal("turning.py", str(tmp_path / "no"))


def test_goal_geometry_measures_how_many_goals_a_flat_box_can_match():
    *_, report = _run("goal_geometry.py", "--samples", "2000")
    rows = {(r["goal_mode"], r["wrist_range"] > 0, r["axis"]): r for r in report["rows"]}
    level, pitched = rows[("any", False, "x")], rows[("any", True, "y")]
    # pitching the palm can only bring more goals within reach of a flat pose
    assert level["share_within"]["0.1"] < pitched["share_within"]["0.1"]
    # both wrist axes reach every face-down pose (the cube's faces are 90 degrees apart)
    assert rows[("any", True, "xy")]["share_within"]["0.1"] > 0.99
    # this hand's adduction turns the palm about its normal: between flexion alone and both
    zy = rows[("any", True, "zy")]["share_within"]["0.1"]
    assert pitched["share_within"]["0.1"] + 0.2 < zy < 0.9
    assert 0.0 < level["mean"] < 1.0


def test_goal_geometry_distance_to_a_flat_pose():
    import torch

    from lookahead_cli.task import quat

    geometry = _load_script("goal_geometry")
    x = torch.tensor([[1.0, 0.0, 0.0]])
    z = torch.tensor([[0.0, 0.0, 1.0]])
    yawed = quat.from_axis_angle(z, torch.tensor([1.0]))
    tilted = quat.multiply(quat.from_axis_angle(x, torch.tensor([0.3])), yawed)
    on_edge = quat.from_axis_angle(x, torch.tensor([math.pi / 4]))
    d = lambda q, reach, axis: float(geometry.distance_to_flat(q, reach, axis)[0])  # noqa: E731
    assert d(yawed, 0.0, "x") < 1e-6  # any yaw of a face-down box is flat
    assert d(tilted, 0.0, "x") == pytest.approx(0.3, abs=1e-6)
    assert d(tilted, 0.5, "x") < 1e-3  # a palm pitched about x takes the tilt
    assert d(tilted, 0.5, "y") == pytest.approx(0.3, abs=1e-6)  # about y it cannot
    assert d(on_edge, 0.0, "x") == pytest.approx(math.pi / 4, abs=1e-6)
    # tilted about both axes: only a palm that pitches and rolls (wrist adduction) takes it
    y = torch.tensor([[0.0, 1.0, 0.0]])
    both = quat.multiply(quat.from_axis_angle(x, torch.tensor([0.3])),
                         quat.multiply(quat.from_axis_angle(y, torch.tensor([0.4])), yawed))
    assert d(both, 0.5, "xy") < 0.02  # the 41 x 41 grid's spacing is 0.025 rad
    assert d(both, 0.5, "x") > 0.2 and d(both, 0.5, "y") > 0.2
    # this hand's adduction (a turn about the vertical, then the pitch) tips the palm
    # sideways only while it is pitched: it takes the two-axis tilt, not a pure roll
    assert d(both, 0.7854, "zy") < 0.03
    assert d(tilted, 0.7854, "zy") > 0.2


def test_goal_geometry_for_the_egg_lying_on_its_side():
    import torch

    from lookahead_cli.task import quat

    geometry = _load_script("goal_geometry")
    x, y, z = torch.eye(3).unsqueeze(1)
    d = lambda q, reach, axis: float(  # noqa: E731
        geometry.distance_to_flat(q, reach, axis, shape="egg")[0])
    yawed = quat.from_axis_angle(z, torch.tensor([1.0]))
    spun = quat.multiply(yawed, quat.from_axis_angle(x, torch.tensor([2.0])))
    assert d(yawed, 0.0, "x") < 1e-6 and d(spun, 0.0, "x") < 1e-6  # it rolls and turns freely
    raised = quat.from_axis_angle(y, torch.tensor([0.5]))  # its long axis raised by 0.5 rad
    assert d(raised, 0.0, "x") == pytest.approx(0.5, abs=1e-6)
    assert d(raised, 0.7854, "y") < 1e-2  # the pitched palm takes it ...
    # ... a roll about x only in part: asin(sin 0.5 cos 0.785)
    assert d(raised, 0.7854, "x") == pytest.approx(math.asin(math.sin(0.5) * math.cos(0.7854)),
                                                   abs=1e-4)
    on_end = quat.from_axis_angle(y, torch.tensor([math.pi / 2]))
    assert d(on_end, 0.7854, "y") == pytest.approx(math.pi / 2 - 0.7854, abs=1e-2)
    with pytest.raises(ValueError, match="shape must be one of"):
        geometry.distance_to_flat(yawed, 0.0, "x", shape="sphere")
    *_, report = _run("goal_geometry.py", "--samples", "2000", "--object", "egg")
    assert report["object"] == "egg"
    rows = {(r["goal_mode"], r["wrist_range"] > 0, r["axis"]): r for r in report["rows"]}
    # the egg's free spin: far more goals within reach of the paper's pitching palm than
    # a box's (about 0.6 against 0.16)
    assert rows[("any", True, "y")]["share_within"]["0.1"] > 0.45


def test_tilt_axes_refuses_a_missing_checkpoint_in_one_line():
    run = ROOT / "examples" / "training" / "cube-roll-mujoco"
    err = _refusal("tilt_axes.py", str(run), "--checkpoint", "step_000000000001")
    assert "has no checkpoint 'step_000000000001'" in err


def test_goal_progress_follows_the_first_goal_of_every_copy():
    run = ROOT / "examples" / "training" / "cube-adduction-mujoco"
    *_, data = _run("goal_progress.py", str(run), "--num-envs", "3",
                    "--set", "task.max_episode_steps=40")
    assert data["copies"] == 3 and data["episode_steps"] == 40
    steps = [r["step"] for r in data["angle_over_time"]]
    assert steps == [0, 8, 16, 24, 32, 40]
    assert data["angle_over_time"][0]["copies"] == 3
    assert sum(r["copies"] for r in data["by_flip"]) == 3
    assert 0 <= data["reached"] + data["fell"] <= 3
    for share in data["within"].values():
        assert 0.0 <= share <= 1.0


def test_goal_progress_classifies_the_face_that_points_down():
    import torch

    from lookahead_cli.task import quat
    from lookahead_cli.task.curriculum import face_up

    gp = _load_script("goal_progress")
    start = quat.identity(5)
    x, z = torch.tensor([[1.0, 0.0, 0.0]]), torch.tensor([[0.0, 0.0, 1.0]])
    turn = lambda axis, a: quat.from_axis_angle(axis, torch.tensor([a]))  # noqa: E731
    goals = torch.cat([
        turn(z, 2.0),                 # a yaw keeps the face on the palm
        turn(x, 0.3),                 # a small tilt too
        turn(x, math.pi / 2),         # a quarter roll brings a side face down
        turn(x, -math.pi / 2 + 0.2),  # so does one the other way
        turn(x, math.pi - 0.1),       # a half roll brings the top face down
    ])
    assert face_up(start)[0].tolist() == [4] * 5  # body z points up
    assert gp.flip_class(start, goals).tolist() == [0, 0, 1, 1, 2]


def test_goal_progress_refuses_a_bad_override_in_one_line():
    run = ROOT / "examples" / "training" / "cube-adduction-mujoco"
    assert "no_such_option" in _refusal("goal_progress.py", str(run),
                                        "--set", "task.no_such_option=1")


def test_goal_progress_on_a_frozen_curriculum_stage():
    run = ROOT / "examples" / "training" / "cube-adduction-mujoco"
    *_, data = _run("goal_progress.py", str(run), "--num-envs", "3", "--stage", "face_down",
                    "--min-angle", "0.2", "--max-angle", "0.5",
                    "--set", "task.max_episode_steps=20")
    assert data["goals"] == "face_down"
    # every face_down goal rolls the resting cube onto a neighbouring face
    assert [r["copies"] for r in data["by_flip"]] == [0, 3, 0]
    start = data["angle_over_time"][0]
    assert 1.57 - 0.01 <= start["q25"] <= start["q75"] <= 1.57 + 0.5 + 0.01


def test_model_ranking_figures_of_a_perfect_and_a_reversed_model():
    import torch

    ranking = _load_script("model_ranking")
    oracle = torch.tensor([[3.0, 1.0, 2.0, 0.0], [0.0, 4.0, 1.0, 2.0]])
    same = ranking.compare(oracle, oracle, elites=1)
    assert same["spearman"] == pytest.approx(1.0) and same["captured"] == pytest.approx(1.0)
    assert same["top_overlap"] == 1.0 and same["return_error"] == 0.0
    # candidate 0 is the mean action: state 0's best, state 1's worst
    assert same["over_mean_action"] == pytest.approx((0.0 + 4.0) / 2)
    worst = ranking.compare(-oracle, oracle, elites=1)
    assert worst["spearman"] == pytest.approx(-1.0) and worst["top_overlap"] == 0.0
    # the reversed model picks each state's worst: 1.5 and 1.75 below the means
    assert worst["captured"] == pytest.approx(-(1.5 + 1.75) / (1.5 + 2.25))
    assert worst["better_than_mean_action"] == 0.0


def test_model_ranking_runs_the_simulator_against_a_shipped_model(tmp_path):
    from typer.testing import CliRunner

    from lookahead_cli.cli import app

    policy = ROOT / "examples" / "pretrained" / "cube-full" / "policy"
    runner = CliRunner()
    data = tmp_path / "data.h5"
    result = runner.invoke(app, ["collect", "--policy-run", str(policy), "--transitions", "16",
                                 "--num-envs", "2", "--out", str(data),
                                 "--set", "sim.options.task.max_episode_steps=4"])
    assert result.exit_code == 0, result.output
    oracle = tmp_path / "oracle"
    result = runner.invoke(app, ["fit-dynamics", "--dataset", str(data), "--dynamics",
                                 "oracle", "--run-dir", str(oracle)])
    assert result.exit_code == 0, result.output
    learned = ROOT / "examples" / "pretrained" / "cube-full" / "dynamics"
    *_, report = _run("model_ranking.py", "--policy-run", str(policy), "--oracle-run",
                      str(oracle), "--dynamics-run", str(learned), "--dynamics-run",
                      str(oracle), "--dataset", str(data), "--states", "4",
                      "--trajectories", "6", "--batch", "2")
    assert report["states"] == 4 and report["oracle_gain"] >= 0.0
    # the simulator scoring its own candidates agrees with itself
    itself = report["models"][str(oracle)]
    assert itself["spearman"] > 0.99 and itself["captured"] == pytest.approx(1.0, abs=1e-3)
    assert report["executed"][str(oracle)] == report["executed"]["oracle"]
    assert -1.0 <= report["models"][str(learned)]["spearman"] <= 1.0
    # a learned model passed as the simulator is refused in one line
    message = _refusal("model_ranking.py", "--policy-run", str(policy), "--oracle-run",
                       str(learned), "--dynamics-run", str(learned), "--dataset", str(data))
    assert "not an oracle run" in message


def test_tilt_reach_finds_the_wrists_pitch():
    *_, report = _run("tilt_reach.py", "--hands", "17", "--axes", "y", "--angles", "0.3",
                      "--starts", "1", "--population", "32", "--iterations", "2",
                      "--horizon", "30")
    (row,) = report["results"]
    # a 0.3 rad pitch is flexion's own motion: the search reaches it in two rounds
    assert (row["hand"], row["axis"], row["goals"], row["reached"]) == (17, "y", 1, 1)
    assert row["closest"][0] <= 0.1


def test_tilt_reach_hold_action_targets_the_joints_where_they_are():
    import numpy as np
    import torch

    from lookahead_cli import registry

    reach = _load_script("tilt_reach")
    sim = registry.load("simulator", "mujoco")
    task = sim.make_task(sim.Options())
    lo, hi = task.joint_targets(-torch.ones(1, task.action_size))[0], \
        task.joint_targets(torch.ones(1, task.action_size))[0]
    q = (lo + 0.25 * (hi - lo)).numpy()
    state = np.zeros((1, task.layout.size), dtype=np.float32)
    state[0, task.layout.slice("joint_pos")] = q
    action = torch.from_numpy(reach.hold_action(task, state))
    assert torch.allclose(task.joint_targets(action)[0], torch.from_numpy(q), atol=1e-5)
    assert torch.allclose(action, torch.full_like(action, -0.5), atol=1e-5)


def test_tilt_reach_refuses_bad_input_in_one_line():
    assert "no oracle" in _refusal("tilt_reach.py", "--sim", "gym")
    assert "unknown simulator plugin" in _refusal("tilt_reach.py", "--sim", "nope")
    assert "--knots" in _refusal("tilt_reach.py", "--knots", "0")


def test_oracle_reach_runs_the_papers_episodes_by_search():
    *_, report = _run("oracle_reach.py", "--hands", "17", "--episodes", "2", "--steps", "20",
                      "--population", "8", "--elites", "2", "--iterations", "1",
                      "--horizon", "10", "--knots", "2", "--replan", "5")
    (row,) = report["results"]
    assert (row["hand"], row["episodes"], row["tolerance"]) == (17, 2, 0.1)
    assert len(row["per_episode"]) == 2 and row["goals"] == sum(row["per_episode"])
    assert row["goals_per_episode"] == row["goals"] / 2 and 0 <= row["falls"] <= 2
    assert report["args"]["goal_mode"] == "any"  # the paper's uniform goals by default


def test_oracle_reach_refuses_bad_input_in_one_line():
    assert "no oracle" in _refusal("oracle_reach.py", "--sim", "gym")
    assert "--replan" in _refusal("oracle_reach.py", "--replan", "0")
    assert "--hands" in _refusal("oracle_reach.py", "--hands", "16")


def test_oracle_fidelity_shows_the_setpoints_make_the_mujoco_oracle_exact():
    *_, report = _run("oracle_fidelity.py", "--sims", "mujoco", "--steps", "8")
    without, with_ = report["results"]
    assert (without["include_setpoints"], with_["include_setpoints"]) == (False, True)
    assert with_["max"] < 1e-3 < without["max"]
    assert "servo_setpoint" in with_["components"]
    assert "no oracle" in _refusal("oracle_fidelity.py", "--sims", "gym")
