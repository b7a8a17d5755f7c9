"""The planted faults through the real commands: layouts matched by name, plugin faults
as one line with exit code 1, a failed manifest and an error log."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import pytest
from typer.testing import CliRunner

from lookahead_cli.cli import app
from lookahead_cli.errors import PluginError

runner = CliRunner()


def run(*args: str):
    return runner.invoke(app, list(args))


def errors(result) -> list[str]:
    return [line for line in result.stderr.splitlines() if line.startswith("error:")]


def manifest(path: Path) -> dict:
    return json.loads((path / "manifest.json").read_text())


def train(root: Path, sim: str, name: str) -> Path:
    out = root / name
    result = run("train-policy", "--sim", sim, "--policy", "steady", "--steps", "16",
                 "--num-envs", "2", "--run-dir", str(out), "--device", "cpu", "--json")
    assert result.exit_code == 0, result.output
    return out


@pytest.fixture
def honest_runs(faulty, tmp_path):
    """A policy run, a dataset and a model run of the honest simulator."""
    policy = train(tmp_path, "honest", "policy")
    data = tmp_path / "data.h5"
    result = run("collect", "--policy-run", str(policy), "--transitions", "120",
                 "--num-envs", "2", "--out", str(data), "--run-dir", str(tmp_path / "col"),
                 "--device", "cpu", "--json")
    assert result.exit_code == 0, result.output
    model = tmp_path / "model"
    result = run("fit-dynamics", "--dataset", str(data), "--dynamics", "exact",
                 "--run-dir", str(model), "--device", "cpu", "--json")
    assert result.exit_code == 0, result.output
    return tmp_path, policy, data, model


def plan_eval(policy: Path, model: Path, out: Path, *extra: str):
    return run("plan-eval", "--policy-run", str(policy), "--dynamics-run", str(model),
               "--episodes", "1", "--num-envs", "1", "--trajectories", "8",
               "--set", "timing_steps=0", "--run-dir", str(out), "--device", "cpu", *extra)


HONEST = "state pos[2] vel[2] prev_action[2] = 6; action 2; goal 2"
RENAMED = "state angle[2] rate[2] last_command[2] = 6; action 2; goal 2"


def test_runs_and_datasets_record_the_full_layout(honest_runs):
    _root, policy, data, model = honest_runs
    for run_dir in (policy, model):
        rec = json.loads((run_dir / "layout.json").read_text())
        assert [c["name"] for c in rec["layout"]["components"]] == ["pos", "vel",
                                                                    "prev_action"]
        assert (rec["action_size"], rec["goal_size"]) == (2, 2)
        assert rec["simulator"] == "honest" and rec["task_class"] == "ReachTask"
    with h5py.File(data) as f:
        assert f.attrs["task_class"] == "ReachTask" and f.attrs["simulator"] == "honest"
    pe = plan_eval(policy, model, honest_runs[0] / "pe")
    assert pe.exit_code == 0, pe.output


def test_plan_eval_refuses_a_same_size_layout_with_other_names(honest_runs):
    root, policy, _data, model = honest_runs
    # the policy run of the honest simulator on the renamed one
    result = plan_eval(policy, model, root / "pe1", "--set", "sim.name=renamed")
    assert result.exit_code == 2, result.output
    (line,) = errors(result)
    assert line.startswith(f"error: layout of policy run {policy} differs from the layout "
                           "of simulator 'renamed' (state components (same size, other "
                           "names or order))")
    assert HONEST in line and RENAMED in line
    # a policy of the renamed simulator with the honest model: the model is refused
    renamed_policy = train(root, "renamed", "policy-renamed")
    result = plan_eval(renamed_policy, model, root / "pe2")
    assert result.exit_code == 2, result.output
    (line,) = errors(result)
    assert line.startswith(f"error: layout of dynamics run {model} differs from the "
                           "layout of simulator 'renamed'")
    assert HONEST in line and RENAMED in line


def test_collect_refuses_a_policy_run_of_another_layout(honest_runs):
    root, policy, _data, _model = honest_runs
    result = run("collect", "--policy-run", str(policy), "--sim", "renamed",
                 "--transitions", "20", "--num-envs", "2", "--run-dir", str(root / "c2"),
                 "--device", "cpu")
    assert result.exit_code == 2, result.output
    (line,) = errors(result)
    assert f"layout of policy run {policy} differs from the layout of simulator " \
           f"'renamed'" in line and HONEST in line and RENAMED in line


def test_fit_refuses_a_dataset_whose_simulator_now_gives_other_names(honest_runs):
    root, _policy, data, _model = honest_runs
    with h5py.File(data, "r+") as f:  # as if the plugin renamed its components since
        f.attrs["simulator"] = "renamed"
    result = run("fit-dynamics", "--dataset", str(data), "--dynamics", "exact",
                 "--run-dir", str(root / "fit2"), "--device", "cpu")
    assert result.exit_code == 2, result.output
    (line,) = errors(result)
    assert line.startswith(f"error: layout of dataset {data} differs from the layout of "
                           "simulator 'renamed' with the dataset's options")


def test_a_fault_in_step_during_collect(faulty, tmp_path):
    out = tmp_path / "col"
    result = run("collect", "--sim", "raising", "--transitions", "200", "--num-envs", "2",
                 "--run-dir", str(out), "--device", "cpu")
    assert result.exit_code == 1, result.output
    (line,) = errors(result)
    partial = out / "transitions.partial-1.h5"
    assert line == (
        f"error: {faulty('raising')} raised in step(): RuntimeError: actuator 3 exploded; "
        f"kept what was collected in {partial} (merge with `lookahead collect --merge "
        f"{partial} --out FILE`) (traceback in {out / 'error.log'}; --debug prints it)")
    assert "Traceback" not in result.stderr
    assert partial.is_file()
    m = manifest(out)
    assert m["status"] == "failed"
    assert m["failure"]["reason"].startswith(f"{faulty('raising')} raised in step()")
    assert m["failure"]["partial_files"] == [str(partial)]
    log = (out / "error.log").read_text()
    assert "Traceback" in log and "actuator 3 exploded" in log and "in step" in log
    # the partial file merges into a dataset
    merged = run("collect", "--merge", str(partial), "--out", str(tmp_path / "m.h5"),
                 "--run-dir", str(tmp_path / "merge"))
    assert merged.exit_code == 0, merged.output


def test_a_fault_in_step_during_training_and_plan_eval(honest_runs, faulty):
    root, policy, _data, model = honest_runs
    out = root / "train-raising"
    result = run("train-policy", "--sim", "raising", "--policy", "steady", "--steps", "64",
                 "--num-envs", "2", "--run-dir", str(out), "--device", "cpu")
    assert result.exit_code == 1, result.output
    assert errors(result)[0].startswith(f"error: {faulty('raising')} raised in step(): "
                                        "RuntimeError: actuator 3 exploded")
    assert manifest(out)["status"] == "failed" and (out / "error.log").is_file()
    pe = root / "pe-raising"
    result = plan_eval(policy, model, pe, "--set", "sim.name=raising", "--set",
                       "sim.options.fail_after=12")
    assert result.exit_code == 1, result.output
    assert "raised in step(): RuntimeError: actuator 3 exploded" in errors(result)[0]
    assert manifest(pe)["status"] == "failed"


def test_debug_raises_the_plugin_error_chained_to_the_cause(faulty, tmp_path):
    result = run("collect", "--sim", "raising", "--transitions", "200", "--num-envs", "2",
                 "--run-dir", str(tmp_path / "col"), "--device", "cpu", "--debug")
    assert isinstance(result.exception, PluginError)
    assert isinstance(result.exception.__cause__, RuntimeError)
    assert manifest(tmp_path / "col")["status"] == "failed"


def test_a_reserved_name_of_the_wrong_size_is_refused_before_running(faulty, tmp_path):
    result = run("collect", "--sim", "badquat", "--transitions", "20", "--num-envs", "2",
                 "--run-dir", str(tmp_path / "col"), "--device", "cpu")
    assert result.exit_code == 2, result.output
    (line,) = errors(result)
    assert line.startswith(f"error: {faulty('badquat')} declares object_quat[3], but "
                           "object_quat is a reserved name of size 4")


def test_a_fault_in_a_collect_worker_process(faulty, tmp_path):
    out = tmp_path / "col"
    result = run("collect", "--sim", "raising", "--transitions", "200", "--num-envs", "2",
                 "--workers", "2", "--run-dir", str(out), "--device", "cpu")
    assert result.exit_code == 1, result.output
    (line,) = errors(result)
    assert line.startswith("error: collect: worker ") and \
        f"{faulty('raising')} raised in step(): RuntimeError: actuator 3 exploded" in line
    assert manifest(out)["status"] == "failed"
    # the worker's own traceback is chained into the log
    log = (out / "error.log").read_text()
    assert "RemoteTraceback" in log and "in step" in log and "actuator 3 exploded" in log


def test_a_fault_in_a_planner_names_the_planner(honest_runs, faulty):
    root, policy, _data, model = honest_runs
    out = root / "pe-exploding"
    result = run("plan-eval", "--policy-run", str(policy), "--dynamics-run", str(model),
                 "--episodes", "1", "--num-envs", "1", "--set", "timing_steps=0",
                 "--planner", "exploding", "--run-dir", str(out), "--device", "cpu")
    assert result.exit_code == 1, result.output
    (line,) = errors(result)
    assert line.startswith(f"error: {faulty('exploding', 'planner')} raised in plan(): "
                           "ValueError: singular matrix")
    assert manifest(out)["status"] == "failed"


def test_a_fault_in_a_policy_plugins_training_code(faulty, tmp_path):
    out = tmp_path / "train"
    result = run("train-policy", "--sim", "honest", "--policy", "crashing", "--steps", "8",
                 "--num-envs", "2", "--run-dir", str(out), "--device", "cpu")
    assert result.exit_code == 1, result.output
    (line,) = errors(result)
    assert line.startswith(f"error: {faulty('crashing', 'policy')} raised in train(): "
                           "ZeroDivisionError: division by zero")
    m = manifest(out)
    assert m["status"] == "failed" and m["failure"]["exception"] == "PluginError"


def test_benchmark_cost_refuses_a_mismatched_layout_before_any_cell(honest_runs):
    root, policy, _data, model = honest_runs
    renamed_policy = train(root, "renamed", "policy-renamed")
    out = root / "cost"
    result = run("benchmark", "cost", "--policy-run", str(renamed_policy), "--dynamics-run",
                 str(model), "--horizon", "1", "--trajectories", "8", "--elites", "1",
                 "--episodes", "1", "--num-envs", "1", "--run-dir", str(out),
                 "--device", "cpu")
    assert result.exit_code == 2, result.output
    (line,) = errors(result)
    assert line.startswith(f"error: layout of dynamics run {model} differs from the "
                           "layout of simulator 'renamed'")
    assert not (out / "cells").exists()
