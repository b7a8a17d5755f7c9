"""Restarts: training episodes that start from archived held, tilted states
(``curriculum.restarts``), in both hand backends."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from lookahead_mujoco.options import MuJoCoOptions
from lookahead_mujoco.plugin import MuJoCoSimulator
from lookahead_rh8d.actuation import build_task, spawn_point
from lookahead_rh8d.options import HandOptions
from lookahead_rh8d.restarts import StateArchive, palm_tilt, palm_tilt_and_axis
from pydantic import ValidationError

from lookahead_cli.errors import UserError
from lookahead_cli.stages.learn import _frozen
from lookahead_cli.task import quat
from lookahead_cli.task.curriculum import GoalCurriculumOptions, RestartOptions, face_up
from tests.fakes.hands import BACKENDS, make_hand_batch


def _settled(backend: str, flexion: float, adduction: float | None = None,
             steps: int = 120) -> tuple[np.ndarray, object]:
    """The state (and layout) after ``steps`` control steps with the fingers open, wrist
    flexion commanded to ``flexion`` (an action in [-1, 1]) and, when given, wrist
    adduction actuated and commanded to ``adduction``."""
    extra = {} if adduction is None else {"wrist_adduction": True}
    batch = make_hand_batch(backend, reset_joint_noise=0.0, reset_position_noise=0.0,
                            task={"spawn_mode": "resting"}, **extra)
    batch.reset(seed=0)
    action = -np.ones((1, batch.task.action_size), dtype=np.float32)
    action[0, 0] = flexion
    if adduction is not None:
        action[0, 17] = adduction
    for _ in range(steps):
        out = batch.step(action)
    state, layout = out["state"].copy(), batch.task.layout
    batch.close()
    return state, layout


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("flexion, adduction", [(-0.5, None), (0.5, None), (0.6, 0.8)])
def test_a_cube_flat_on_a_pitched_palm_has_no_palm_tilt(backend: str, flexion: float,
                                                        adduction: float | None) -> None:
    """The archive's tilt is measured against the palm's normal (rot_z(adduction)
    rot_y(-flexion) z): the cube lying on the palm pitched either way, or pitched and
    turned on the 18-joint hand, is tilted in the world and not on the palm."""
    state, layout = _settled(backend, flexion, adduction)
    world = float(face_up(torch.from_numpy(state[:, layout.slice("object_quat")])
                          .double())[1][0])
    assert world > 0.25, world  # the palm pitched it in the world ...
    index = None if adduction is None else 17
    assert float(palm_tilt(state, layout, index)[0]) < 0.08  # ... not on the palm


@pytest.mark.parametrize("backend", BACKENDS)
def test_load_state_puts_a_copy_at_a_state(backend: str) -> None:
    batch = make_hand_batch(backend, env_ids=(0, 1))
    batch.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(20):
        out = batch.step(rng.uniform(-1, 1, (2, batch.task.action_size)).astype(np.float32))
    row = out["state"][0].copy()
    batch.physics.load_state(1, row)
    back = np.empty_like(row)
    batch.physics.read(1, back)
    lay = batch.task.layout
    for name in ("joint_pos", "object_pos", "object_quat", "object_linvel"):
        np.testing.assert_allclose(back[lay.slice(name)], row[lay.slice(name)], atol=1e-5,
                                   err_msg=name)
    batch.close()


def _row(layout, tilt: float = 0.3, speed: float = 0.0, offset: float = 0.0,
         about=(1.0, 0.0, 0.0)) -> np.ndarray:
    row = np.zeros(layout.size, dtype=np.float32)
    axis = torch.tensor([about], dtype=torch.float64)
    row[layout.slice("object_quat")] = quat.from_axis_angle(
        axis, torch.tensor([tilt], dtype=torch.float64))[0].numpy()
    row[layout.slice("object_pos")] = np.array(spawn_point(HandOptions())) + [offset, 0, 0]
    row[layout.slice("object_linvel")] = [speed, 0.0, 0.0]
    return row


def test_the_archive_keeps_held_tilted_states_in_a_ring() -> None:
    layout = build_task(HandOptions()).layout
    options = RestartOptions(share=0.5, capacity=3, add_per_step=2)
    archive = StateArchive(options, layout, np.array(spawn_point(HandOptions())), None, 0)
    rows = np.stack([_row(layout), _row(layout, tilt=0.05), _row(layout, speed=0.5),
                     _row(layout, offset=0.1), _row(layout, tilt=0.4)])
    assert archive.qualifies(rows).tolist() == [True, False, False, False, True]
    assert archive.offer(rows, np.array([True, True, True, True, False])) == 1
    assert archive.offer(np.stack([rows[0]] * 5), np.ones(5, bool)) == 2  # at most 2
    assert archive.size == 3
    archive.offer(rows[4:], np.ones(1, bool))  # full: replaces the oldest
    assert archive.size == 3 and archive.added == 4
    assert math.isclose(float(palm_tilt(archive.rows[:1], layout, None)[0]), 0.4,
                        abs_tol=1e-5)
    drawn = archive.draw(10)
    assert drawn.shape == (10, layout.size)
    saved = archive.state_dict()
    again = StateArchive(options, layout, np.array(spawn_point(HandOptions())), None, 9)
    again.load_state_dict(saved)
    np.testing.assert_array_equal(again.rows, archive.rows)
    np.testing.assert_array_equal(again.draw(10), archive.draw(10))  # same draws on
    assert again.metrics()["restart_archive_size"] == 3
    with pytest.raises(UserError, match="restart archive is unreadable"):
        again.load_state_dict({**saved, "rows": saved["rows"][:-3] + "!!!"})
    with pytest.raises(UserError, match="holds 7-value states"):
        again.load_state_dict({**saved, "columns": 7})


def test_the_archive_can_keep_tilts_about_one_heading_only() -> None:
    """tilt_heading 0 keeps tilts about the world's x axis either way (toward the thumb
    or the little finger), not those about y, which the palm's pitch gives."""
    layout = build_task(HandOptions()).layout
    spawn = np.array(spawn_point(HandOptions()))
    rows = np.stack([_row(layout), _row(layout, tilt=-0.3), _row(layout, about=(0, 1, 0)),
                     _row(layout, about=(0.8, 0.6, 0)), _row(layout, about=(0.95, 0.31, 0))])
    tilt, axis = palm_tilt_and_axis(rows, layout, None)
    np.testing.assert_allclose(tilt, 0.3, atol=1e-5)
    np.testing.assert_allclose(np.abs(axis[0]), [1, 0, 0], atol=1e-5)
    anyway = StateArchive(RestartOptions(share=0.5), layout, spawn, None, 0)
    assert anyway.qualifies(rows).all()
    x_only = StateArchive(RestartOptions(share=0.5, tilt_heading=0.0), layout, spawn, None, 0)
    # headings 0, 180 (the negative tilt), 90, 36.9 and 18 degrees; spread 0.4 rad = 22.9
    assert x_only.qualifies(rows).tolist() == [True, True, False, False, True]


def test_restarts_need_the_curriculum_and_are_never_evaluated() -> None:
    with pytest.raises(ValidationError, match="restarts.share needs curriculum.enabled"):
        GoalCurriculumOptions(restarts={"share": 0.5})
    on = GoalCurriculumOptions(enabled=True, stages=["any"], start_angle=math.pi,
                               restarts={"share": 0.5})
    assert _frozen(on.model_dump()).restarts.share == 0.0


RESTARTS = GoalCurriculumOptions(
    enabled=True, stages=["any"], start_angle=math.pi,
    restarts={"share": 0.9, "min_tilt": 0.0, "max_speed": 1.0, "max_angular_speed": 100.0,
              "refresh_every": 1, "pool": 8, "add_per_step": 4})


def _restarted_run(workers: int):
    sim = MuJoCoSimulator()
    opts = MuJoCoOptions(num_workers=workers, task={"max_episode_steps": 6})
    env = sim.make_env(opts, 4, seed=3)
    env.set_curriculum(RESTARTS)
    state, _goal = env.reset(5)
    lay = env.task.layout
    hold = state[:, lay.slice("prev_action")].copy()
    firsts = []
    for _ in range(30):
        res = env.step(hold)
        done = res.terminated | res.truncated
        firsts.extend(res.state[done])
    saved = env.curriculum_state()
    metrics = env.curriculum_metrics()
    env.close()
    return np.array(firsts), saved, metrics


@pytest.mark.parametrize("workers", [1, 2])
def test_episodes_start_from_archived_states(workers: int) -> None:
    firsts, saved, metrics = _restarted_run(workers)
    assert metrics["restart_archive_size"] > 0
    archive = StateArchive(RESTARTS.restarts, build_task(MuJoCoOptions()).layout,
                           np.array(spawn_point(MuJoCoOptions())), None, 0)
    archive.load_state_dict(saved["restart_archive"])
    rows = archive.rows[:archive.size]
    # a restarted episode's first state is an archived one (its joints and object pose)
    lay = build_task(MuJoCoOptions()).layout
    cols = np.r_[lay.slice("joint_pos"), lay.slice("object_pos")]
    gaps = np.abs(firsts[:, None, cols] - rows[None, :, cols]).max(axis=2).min(axis=1)
    assert (gaps < 1e-4).sum() >= len(firsts) // 2, gaps


def test_a_resumed_env_has_the_archive() -> None:
    _firsts, saved, _m = _restarted_run(1)
    env = MuJoCoSimulator().make_env(MuJoCoOptions(task={"max_episode_steps": 6}), 4, seed=3)
    env.set_curriculum(RESTARTS)
    env.load_curriculum_state(saved)
    again = env.curriculum_state()["restart_archive"]
    for key in ("size", "next", "added", "rows"):  # its draws go on (the pools redrawn)
        assert again[key] == saved["restart_archive"][key], key
    env.close()
