"""The goal curriculum and resting spawns in the PyBullet vector env."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from lookahead_pybullet.options import PyBulletOptions
from lookahead_pybullet.plugin import PyBulletSimulator

from lookahead_cli.contracts import CurriculumEnv
from lookahead_cli.errors import UserError
from lookahead_cli.task import quat
from lookahead_cli.task.curriculum import GoalCurriculumOptions
from tests.fakes.hands import BACKENDS

SIM = PyBulletSimulator()

LOOSE = {"max_episode_steps": 10}
CURRICULUM = GoalCurriculumOptions(enabled=True, window=4, start_angle=0.5, min_angle=0.3)
#: a later level, loaded part way: goals up to 3 rad away
WIDE = {"stage_index": 0, "max_angle": 3.0, "promotions": 5, "goals_seen": 0, "outcomes": []}


def _hold(state: np.ndarray, env) -> np.ndarray:
    """Actions that hold every joint where it is (the previous action)."""
    return state[:, env.task.layout.slice("prev_action")].copy()


def _distances(state: np.ndarray, goal: np.ndarray) -> np.ndarray:
    return quat.rotation_distance(torch.from_numpy(state[:, 37:41].copy()),
                                  torch.from_numpy(goal.copy())).numpy()


def _run(workers: int, steps: int = 30):
    env = SIM.make_env(PyBulletOptions(num_workers=workers, task=LOOSE), 4, seed=3)
    assert isinstance(env, CurriculumEnv)
    env.set_curriculum(CURRICULUM)
    state, goal = env.reset(5)
    first = _distances(state, goal)
    rng = np.random.default_rng(0)
    goals, outcomes, new = [], 0, []
    for t in range(2 * steps):
        if t == steps:
            env.load_curriculum_state(WIDE)
        res = env.step(rng.uniform(-1, 1, (4, env.task.action_size)).astype(np.float32))
        goals.append(res.goal.copy())
        done = res.terminated | res.truncated
        if t >= steps:  # outcomes counted, and goals drawn at resets, after the change
            outcomes += int(res.info["success"].sum() + (done & ~res.info["success"]).sum())
            new.extend(_distances(res.state, res.goal)[done])
    saved = env.curriculum_state()
    env.close()
    return first, np.stack(goals), np.array(new), outcomes, saved


def test_curriculum_goals_follow_the_level_whatever_the_number_of_workers() -> None:
    first_1, goals_1, new_1, outcomes_1, state_1 = _run(1)
    first_2, goals_2, new_2, outcomes_2, state_2 = _run(2)
    np.testing.assert_array_equal(goals_1, goals_2)
    assert state_1 == state_2
    # first goals: in the first level's band around the spawn orientation
    assert first_1.min() >= CURRICULUM.min_angle - 1e-4
    assert first_1.max() <= CURRICULUM.start_angle + 1e-4
    # after the level changed, the workers drew goals in the wider band
    assert len(new_1) >= 8 and new_1.max() > 1.0, new_1
    assert new_1.min() >= CURRICULUM.min_angle - 1e-4 and new_1.max() <= 3.0 + 1e-4
    # every goal's outcome was counted (reached, or abandoned when its episode ended)
    assert state_1["goals_seen"] == outcomes_1 > 0


def test_a_saved_curriculum_continues_in_a_new_env() -> None:
    *_, saved = _run(1, steps=40)
    env = SIM.make_env(PyBulletOptions(task=LOOSE), 4, seed=3)
    env.set_curriculum(CURRICULUM)
    env.load_curriculum_state(saved)
    assert env.curriculum_state() == saved
    env.close()


def test_without_a_curriculum_the_env_reports_none() -> None:
    env = SIM.make_env(PyBulletOptions(), 1, seed=0)
    assert env.curriculum_state() == {} and env.curriculum_metrics() == {}
    env.close()


def _tilt_after(spawn_mode: str, steps: int = 60) -> np.ndarray:
    """Rotation (rad) of the object over its first second, the hand held still."""
    env = SIM.make_env(PyBulletOptions(task={"spawn_mode": spawn_mode}), 6, seed=2)
    state, _ = env.reset(9)
    q0 = torch.from_numpy(state[:, 37:41].copy())
    hold = _hold(state, env)
    for _ in range(steps):
        res = env.step(hold)
    env.close()
    return quat.rotation_distance(q0, torch.from_numpy(res.state[:, 37:41].copy())).numpy()


def test_resting_spawns_lie_still_where_uniform_spawns_topple() -> None:
    resting, uniform = _tilt_after("resting"), _tilt_after("uniform")
    assert float(resting.max()) < 0.15, resting
    assert float(uniform.mean()) > 2 * float(resting.mean()) + 0.1, (uniform, resting)


def test_no_goal_is_reached_the_step_it_is_drawn() -> None:
    # vertical spawns and goals were drawn independently: 1 in 20 episodes began solved
    opts = PyBulletOptions(task={"goal_mode": "vertical", "success_tolerance": 0.3})
    env = SIM.make_env(opts, 8, seed=0)
    for seed in range(6):
        state, goal = env.reset(seed)
        d = quat.rotation_distance(torch.from_numpy(state[:, 37:41].copy()),
                                   torch.from_numpy(goal))
        assert float(d.min()) > 0.3
    env.close()



def _step_with_a_yawed_goal(level, yaw: float) -> dict:
    """One held step of a resting object whose goal is its own orientation yawed by
    ``yaw`` rad, under a curriculum ``level``: the step's outputs."""
    from tests.fakes.hands import make_hand_batch

    batch = make_hand_batch("pybullet", task={"spawn_mode": "resting"})
    batch.set_goal_level(level)
    batch.reset(0)
    q = torch.from_numpy(batch.state[:, batch.quat].copy())
    turn = quat.from_axis_angle(torch.tensor([[0.0, 0.0, 1.0]]), torch.tensor([yaw]))
    batch.goal[:] = quat.multiply(turn, q).numpy()
    out = batch.step(batch.state[:, batch.prev].copy())
    batch.close()
    return out


def test_a_training_tolerance_scores_successes_the_task_would_not() -> None:
    """A goal 0.3 rad from the resting object: within a curriculum level's training
    tolerance of 0.4 it is reached (bonus, new goal), under the task's 0.1 it is not."""
    from lookahead_cli.task.curriculum import GoalLevel

    loose = _step_with_a_yawed_goal(GoalLevel("yaw", 0.6, 0.45, tolerance=0.4), 0.3)
    strict = _step_with_a_yawed_goal(GoalLevel("yaw", 0.6, 0.45), 0.3)
    assert bool(loose["success"][0]) and not bool(strict["success"][0])
    assert float(loose["reward"][0] - strict["reward"][0]) == pytest.approx(250.0, abs=1.0)


def test_a_training_tolerance_must_be_looser_than_the_tasks() -> None:
    env = SIM.make_env(PyBulletOptions(), 1, seed=0)
    with pytest.raises(UserError, match="start_tolerance"):
        env.set_curriculum(GoalCurriculumOptions(enabled=True, start_tolerance=0.05))
    env.close()


def test_a_roll_level_scores_goals_without_the_yaw() -> None:
    """A goal 0.5 rad of yaw from the resting object: under a roll level (the tilt metric)
    it is reached at once, under a tilt level (the full rotation) it is not."""
    from lookahead_cli.task.curriculum import GoalLevel

    roll = _step_with_a_yawed_goal(GoalLevel("roll", 0.6, 0.2), 0.5)
    tilt = _step_with_a_yawed_goal(GoalLevel("tilt", 0.6, 0.2), 0.5)
    assert bool(roll["success"][0]) and not bool(tilt["success"][0])


def test_a_level_change_rescores_with_both_its_tolerance_and_its_metric() -> None:
    """From a loose-tolerance roll level to one at the task's tolerance: the second must
    not keep the first one's tolerance (both score with the tilt metric)."""
    from lookahead_cli.task.curriculum import GoalLevel
    from tests.fakes.hands import make_hand_batch

    batch = make_hand_batch("pybullet", task={"spawn_mode": "resting"})
    batch.set_goal_level(GoalLevel("roll", 0.6, 0.45, tolerance=0.4))
    assert batch._scored.options.success_tolerance == pytest.approx(0.4)
    batch.set_goal_level(GoalLevel("roll", 0.6, 0.2))
    assert batch._scored.options.success_tolerance == pytest.approx(0.1)
    assert batch._scored.options.goal_metric == "tilt"
    batch.set_goal_level(None)
    assert batch._scored is batch.task
    batch.close()


# ------------------------------------------------ a schedule of the object's rounding


def _hand(backend: str, copies: int, **options):
    """``copies`` copies of ``backend`` in this process, and each copy's corner radius."""
    if backend == "pybullet":
        env = SIM.make_env(PyBulletOptions(num_workers=1, **options), copies, seed=0)
        return env, lambda i: env._local.physics.sims[i].asset.corner_radius
    from lookahead_mujoco.options import MuJoCoOptions
    from lookahead_mujoco.plugin import MuJoCoSimulator

    env = MuJoCoSimulator().make_env(MuJoCoOptions(num_workers=1, **options), copies, seed=0)
    return env, lambda i: env._local.physics.scenes[i].geometry.corner_radius


ROUNDING = GoalCurriculumOptions(enabled=True, stages=["any"], start_angle=math.pi,
                                 schedule={"option": "rounding", "values": [0.5, 0.0],
                                           "window": 10**6})


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_scheduled_rounding_reaches_each_copy_when_its_next_episode_starts(backend) -> None:
    env, radius = _hand(backend, 2, task={"max_episode_steps": 4})
    env.set_curriculum(ROUNDING)
    state, _ = env.reset(0)
    assert radius(0) > 0 and radius(1) > 0  # the schedule's first value: rounded
    hold = _hold(state, env)
    env.step(hold)
    seen = env.curriculum_state()["goals_seen"]
    env.load_curriculum_state({**env.curriculum_state(), "schedule_index": 1})
    assert env.curriculum_metrics()["curriculum_rounding"] == 0.0
    for _ in range(3):  # the episodes under way end on the rounded cube ...
        res = env.step(hold)
        assert radius(0) > 0 or res.truncated.all()
    assert res.truncated.all() and not res.terminated.any()
    # ... their goals are left out of the new value's count, and the next episodes
    # run on the sharp cube, theirs counted
    assert env.curriculum_state()["goals_seen"] == seen
    assert radius(0) == 0 and radius(1) == 0
    for _ in range(4):
        res = env.step(hold)
    assert res.truncated.all()
    assert env.curriculum_state()["goals_seen"] == seen + 2
    env.close()


@pytest.mark.parametrize(("options", "schedule", "match"), [
    ({"object": "egg"}, {"option": "rounding", "values": [0.5, 0.0]}, "rounding 0.5"),
    ({}, {"option": "size", "values": [1.2, 1.0]}, "changes only rounding, density"),
])
def test_a_schedule_the_simulator_cannot_follow_is_refused(options, schedule, match) -> None:
    env = SIM.make_env(PyBulletOptions(**options), 1, seed=0)
    with pytest.raises(UserError, match=match):
        env.set_curriculum(GoalCurriculumOptions(enabled=True, stages=["any"],
                                                 start_angle=math.pi, schedule=schedule))
    env.close()


def test_a_review_share_runs_episodes_on_earlier_values_and_leaves_them_uncounted() -> None:
    review = ROUNDING.model_copy(update={"schedule": ROUNDING.schedule.model_copy(
        update={"review_share": 0.5})})
    env, radius = _hand("mujoco", 8, task={"max_episode_steps": 2})
    env.set_curriculum(review)
    env.load_curriculum_state({**env.curriculum_state(), "schedule_index": 1})
    state, _ = env.reset(0)
    hold = _hold(state, env)
    rounded, counted = 0, 0
    for _ in range(3):  # three episodes of every copy
        rounded += sum(radius(i) > 0 for i in range(8))
        before = env.curriculum_state()["goals_seen"]
        env.step(hold)
        assert env.step(hold).truncated.all()
        counted += env.curriculum_state()["goals_seen"] - before
    # about half of the 24 episodes ran on the earlier, rounded cube; only the others'
    # goals were counted
    assert 4 <= rounded <= 20 and counted == 24 - rounded
    env.close()
