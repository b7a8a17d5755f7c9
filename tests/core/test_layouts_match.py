"""Layouts matched by name, reserved component names, plugin faults as PluginError, and
failed runs recorded (unit level; the commands are in tests/plugins_faulty)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from lookahead_cli import runs
from lookahead_cli.checks import checked_dynamics, checked_env, checked_policy
from lookahead_cli.contracts import DynamicsModel, Policy, StateLayout, StepResult, VectorEnv
from lookahead_cli.errors import PluginError, UserError
from lookahead_cli.layouts import (
    RESERVED,
    FullLayout,
    check_reserved,
    read_run_layout,
    require_match,
    write_run_layout,
)

HAND = StateLayout((("joint_pos", 3), ("joint_vel", 3), ("object_quat", 4),
                    ("prev_action", 2)))


def test_same_sizes_other_names_are_refused_with_both_layouts():
    other = StateLayout((("a", 3), ("b", 3), ("c", 4), ("d", 2)))
    with pytest.raises(UserError) as err:
        require_match(FullLayout(HAND, 2, 4, "sim-a", "TaskA"),
                      FullLayout(other, 2, 4, "sim-b", "TaskB"), "simulator 'a'", "run R")
    msg = str(err.value)
    assert msg.startswith("layout of run R differs from the layout of simulator 'a' "
                          "(state components (same size, other names or order))")
    assert "state a[3] b[3] c[4] d[2] = 12; action 2; goal 4 (simulator sim-b, task TaskB)" \
        in msg
    assert "joint_pos[3] joint_vel[3] object_quat[4] prev_action[2] = 12" in msg


def test_order_action_and_goal_sizes_count_simulator_names_do_not():
    swapped = StateLayout(tuple(reversed(HAND.components)))
    with pytest.raises(UserError, match="same size, other names or order"):
        require_match(FullLayout(HAND), FullLayout(swapped), "x", "y")
    with pytest.raises(UserError, match=r"\(action size and goal size\)"):
        require_match(FullLayout(HAND, 2, 4), FullLayout(HAND, 3, 1), "x", "y")
    # two backends of one hand share their layout; unknown sizes are not compared
    require_match(FullLayout(HAND, 2, 4, "pybullet"), FullLayout(HAND, 2, None, "mujoco"),
                  "x", "y")


def test_full_layout_round_trips_through_a_run_directory(tmp_path):
    rec = FullLayout(HAND, 2, 4, "pybullet", "InHandTask")
    assert read_run_layout(tmp_path) is None
    write_run_layout(tmp_path, rec)
    assert read_run_layout(tmp_path) == rec
    assert json.loads((tmp_path / "layout.json").read_text())["layout"]["size"] == 12
    (tmp_path / "layout.json").write_text("{}")
    with pytest.raises(UserError, match="is not a layout record"):
        read_run_layout(tmp_path)


@pytest.mark.parametrize("components, action, words", [
    ((("object_quat", 3),), 2, "object_quat[3], but object_quat is a reserved name of "
                               "size 4"),
    ((("prev_action", 3),), 2, "prev_action[3], but prev_action is a reserved name of "
                               "size 2 (the action size"),
    ((("joint_pos", 4), ("joint_vel", 3)), 2, "joint_vel[3], but joint_vel is a reserved "
                                              "name of size 4 (the size of joint_pos"),
    ((("object_pos", 3), ("object_pos", 3)), 2, "repeats object_pos"),
    ((("x", 0),), 2, "component x of size 0"),
])
def test_reserved_names_of_the_wrong_size_are_refused(components, action, words):
    with pytest.raises(UserError) as err:
        check_reserved(StateLayout(components), action, "plugin P")
    assert str(err.value).startswith("plugin P ") and words in str(err.value)


def test_a_correct_layout_and_free_names_pass():
    check_reserved(HAND, 2, "plugin P")
    check_reserved(StateLayout((("angle", 4), ("whatever", 1))), 2, "plugin P")


def test_every_reserved_name_is_documented_with_its_size():
    doc = (Path(__file__).resolve().parents[2] / "docs" / "plugins.md").read_text()
    for name, reserved in RESERVED.items():
        size = {"action": "action size", "joint_pos": "size of `joint_pos`",
                "any": "any"}.get(str(reserved.size), str(reserved.size))
        assert f"| `{name}` | {size} |" in doc, name


# ------------------------------------------------------------------ faults in plugins


class _Env(VectorEnv):
    def __init__(self, layout: StateLayout = HAND) -> None:
        self.num_envs, self.max_episode_steps, self.control_dt = 2, 10, 0.1
        self.task = _Task(layout)

    def reset(self, seed=None):
        raise ValueError("no physics client")

    def step(self, action):
        return StepResult(*([np.zeros(1)] * 5))


class _Task:
    def __init__(self, layout: StateLayout) -> None:
        self.layout, self.action_size, self.goal_size, self.obs_size = layout, 2, 4, 16


class _Policy(Policy):
    obs_size, action_size = 4, 2

    def act(self, obs, deterministic=False):
        raise KeyError("weights")

    def distribution_and_value(self, obs):
        raise ZeroDivisionError("std")

    def save(self, directory):
        pass


class _Model(DynamicsModel):
    layout, action_size = HAND, 2

    def predict(self, state, action):
        raise RuntimeError("CUDA error")

    def save(self, directory):
        pass


def test_exceptions_inside_a_plugin_become_one_plugin_error_line():
    label = "simulator plugin 'x' (x-dist 1.0)"
    env = checked_env(_Env(), label)
    with pytest.raises(PluginError) as err:
        env.reset(seed=0)
    assert str(err.value) == f"{label} raised in reset(): ValueError: no physics client"
    assert isinstance(err.value.__cause__, ValueError) and err.value.exit_code == 1
    policy = checked_policy(_Policy(), "policy plugin 'p' (p 2)")
    with pytest.raises(PluginError, match=r"^policy plugin 'p' \(p 2\) raised in act\(\): "
                                          "KeyError: 'weights'"):
        policy.act(torch.zeros(1, 4))
    with pytest.raises(PluginError, match="raised in distribution_and_value"):
        policy.distribution_and_value(torch.zeros(1, 4))
    model = checked_dynamics(_Model(), "dynamics plugin 'm' (m 3)")
    with pytest.raises(PluginError, match="raised in predict\\(\\): RuntimeError: CUDA"):
        model.predict(torch.zeros(1, 12), torch.zeros(1, 2))


def test_a_user_error_from_a_plugin_passes_unchanged():
    class Refusing(_Env):
        def reset(self, seed=None):
            raise UserError("object 'pear' is not shipped")

    with pytest.raises(UserError) as err:
        checked_env(Refusing(), "plugin").reset()
    assert not isinstance(err.value, PluginError)


def test_the_env_wrapper_refuses_a_reserved_name_of_the_wrong_size():
    bad = StateLayout((("object_quat", 3),))
    with pytest.raises(UserError, match="plugin B declares object_quat\\[3\\]"):
        checked_env(_Env(bad), "plugin B")


def test_a_run_that_ends_by_an_exception_is_marked_failed(tmp_path):
    with pytest.raises(PluginError):
        with runs.recording_failures() as opened:
            run = runs.RunDir(tmp_path / "r", "collect")
            run.write_manifest("running")
            (run.path / "transitions.partial-1.h5").write_bytes(b"")  # e.g. training's
            done = runs.RunDir(tmp_path / "done", "collect")
            done.write_manifest("finished")
            err = PluginError("plugin X raised in step(): RuntimeError: boom")
            err.partial_files.append("data.partial-1.h5")
            raise err
    assert opened == [run, done]
    manifest = json.loads((tmp_path / "r" / "manifest.json").read_text())
    assert manifest["status"] == "failed"
    assert manifest["failure"]["exception"] == "PluginError"
    assert manifest["failure"]["partial_files"] == [
        "data.partial-1.h5", str(tmp_path / "r" / "transitions.partial-1.h5")]
    assert manifest["failure"]["reason"].startswith("plugin X raised in step()")
    assert "Traceback" in (tmp_path / "r" / "error.log").read_text()
    # a run that finished is left alone; Ctrl-C is not a failure
    assert json.loads((tmp_path / "done" / "manifest.json").read_text())["status"] == \
        "finished"
    with pytest.raises(KeyboardInterrupt):
        with runs.recording_failures():
            stopped = runs.RunDir(tmp_path / "s", "collect")
            stopped.write_manifest("running")
            raise KeyboardInterrupt
    assert json.loads((tmp_path / "s" / "manifest.json").read_text())["status"] == "running"


def test_embedding_places_each_old_entry_by_component_name() -> None:
    from lookahead_cli.layouts import embedding

    old = StateLayout((("joint_pos", 2), ("object_pos", 1), ("prev_action", 2)))
    grown = StateLayout((("joint_pos", 3), ("object_pos", 1), ("extra", 1),
                         ("prev_action", 3)))
    assert embedding(old, grown) == [0, 1, None, 2, None, 3, 4, None]
    reordered = StateLayout((("prev_action", 2), ("joint_pos", 2), ("object_pos", 1)))
    assert embedding(old, reordered) == [3, 4, 0, 1, 2]
    assert embedding(old, old) == [0, 1, 2, 3, 4]


def test_embedding_refuses_a_layout_that_loses_entries() -> None:
    from lookahead_cli.layouts import embedding

    old = StateLayout((("joint_pos", 2), ("object_pos", 1)))
    with pytest.raises(UserError, match=r"object_pos\[1\] is missing"):
        embedding(old, StateLayout((("joint_pos", 2),)))
    with pytest.raises(UserError, match=r"joint_pos\[2\] is missing from or smaller"):
        embedding(old, StateLayout((("joint_pos", 1), ("object_pos", 1))))
