"""The goal curriculum: promotion rule, saved state, goal distances, resting spawns."""

from __future__ import annotations

import math

import pytest
import torch

from lookahead_cli.task import quat
from lookahead_cli.task.curriculum import (
    MAX_REST_TILT,
    GoalCurriculum,
    GoalCurriculumOptions,
    GoalLevel,
    resting_orientation,
    sample_goal_near,
)
from lookahead_cli.task.inhand import InHandTask, InHandTaskOptions


def _curriculum(**kw: object) -> GoalCurriculum:
    return GoalCurriculum(GoalCurriculumOptions(enabled=True, **kw))


def test_promotes_only_on_a_full_window_above_the_threshold() -> None:
    c = _curriculum(window=10, promote_at=0.6, start_angle=0.4, angle_step=0.2)
    assert not c.record(reached=5, abandoned=0)  # window not full
    assert not c.record(reached=0, abandoned=5)  # full, share 0.5 < 0.6
    assert c.level.max_angle == pytest.approx(0.4)
    assert c.record(reached=7, abandoned=0)  # last 10: 2 misses, share 0.8
    assert c.level.max_angle == pytest.approx(0.6)
    assert math.isnan(c.success_share)  # the window restarts
    assert c.promotions == 1


def test_demotes_on_a_full_window_below_demote_at_but_not_below_the_start() -> None:
    c = _curriculum(window=10, promote_at=0.5, demote_at=0.2, start_angle=0.4,
                    angle_step=0.2)
    assert c.record(reached=6, abandoned=4)  # share 0.6: promoted to 0.6
    assert not c.record(reached=1, abandoned=5)  # window not full yet
    assert c.record(reached=0, abandoned=4)  # full, share 0.1 < 0.2: narrowed
    assert c.level.max_angle == pytest.approx(0.4) and c.demotions == 1
    assert math.isnan(c.success_share)  # the window restarts
    # at the stage's start angle it stays put, and between the two bars nothing changes
    assert not c.record(reached=0, abandoned=10)
    assert c.level.max_angle == pytest.approx(0.4) and c.demotions == 1
    assert not c.record(reached=3, abandoned=7)  # share 0.3
    assert c.state_dict()["demotions"] == 1
    with pytest.raises(ValueError, match="demote_at"):
        GoalCurriculumOptions(promote_at=0.4, demote_at=0.4)


def test_stages_follow_each_other_and_stop_at_the_last() -> None:
    c = _curriculum(window=1, promote_at=1.0, start_angle=3.0, angle_step=1.0,
                    stages=["yaw", "any"])
    assert c.level.stage == "yaw"
    assert c.record(1, 0) and c.level.max_angle == pytest.approx(math.pi)
    assert c.record(1, 0) and c.level == GoalLevel("any", 3.0, c.options.min_angle)
    assert c.record(1, 0) and c.finished
    assert not c.record(1, 0)
    assert c.level.stage == "any" and c.level.max_angle == pytest.approx(math.pi)


def test_state_round_trip_continues_identically() -> None:
    a = _curriculum(window=8, promote_at=0.5)
    for reached, abandoned in [(3, 1), (2, 5), (4, 0), (1, 1)]:
        a.record(reached, abandoned)
    b = _curriculum(window=8, promote_at=0.5)
    b.load_state_dict(a.state_dict())
    assert b.state_dict() == a.state_dict()
    for reached, abandoned in [(5, 0), (0, 3), (6, 1)]:
        assert a.record(reached, abandoned) == b.record(reached, abandoned)
    assert b.state_dict() == a.state_dict()


def test_a_saved_stage_beyond_this_runs_stages_is_refused() -> None:
    c = _curriculum(stages=["yaw"])
    state = c.state_dict()
    state["stage_index"] = 2
    with pytest.raises(ValueError, match="stage 2"):
        c.load_state_dict(state)


def test_min_angle_must_be_below_start_angle() -> None:
    with pytest.raises(ValueError, match="min_angle"):
        GoalCurriculumOptions(min_angle=0.5, start_angle=0.4)


@pytest.mark.parametrize("stage", ["yaw", "tilt", "any"])
def test_goals_lie_in_the_band_around_the_current_orientation(stage: str) -> None:
    gen = torch.Generator().manual_seed(3)
    level = GoalLevel(stage, 0.7, 0.2)  # type: ignore[arg-type]
    current = quat.random_uniform(200, gen)
    goals = torch.stack([sample_goal_near(q, level, gen) for q in current])
    d = quat.rotation_distance(current, goals)
    assert float(d.min()) >= 0.2 - 1e-5 and float(d.max()) <= 0.7 + 1e-5
    assert float(d.max()) > 0.6 and float(d.min()) < 0.3  # the band is used, not one value


def test_yaw_goals_keep_the_vertical_axis_of_the_object() -> None:
    gen = torch.Generator().manual_seed(4)
    current = quat.random_uniform(50, gen)
    goals = torch.stack([sample_goal_near(q, GoalLevel("yaw", math.pi, 0.2), gen)
                         for q in current])
    up = torch.tensor([[0.0, 0.0, 1.0]]).expand(50, 3)
    # the body axis that points up stays up: R_goal^T z == R_current^T z
    body_up_cur = quat.rotate(quat.conjugate(current), up)
    body_up_goal = quat.rotate(quat.conjugate(goals), up)
    assert torch.allclose(body_up_cur, body_up_goal, atol=1e-5)


def test_tilt_goals_turn_about_a_horizontal_axis_of_any_heading() -> None:
    gen = torch.Generator().manual_seed(5)
    current = quat.random_uniform(200, gen)
    goals = torch.stack([sample_goal_near(q, GoalLevel("tilt", 1.0, 0.2), gen)
                         for q in current])
    turn = quat.difference(goals, current)  # goal = turn * current, in the world frame
    axis = turn[:, :3] / turn[:, :3].norm(dim=1, keepdim=True)
    assert float(axis[:, 2].abs().max()) < 1e-4  # no part about the vertical
    heading = torch.atan2(axis[:, 1], axis[:, 0])
    assert float(heading.max() - heading.min()) > 5.0  # every heading is drawn


@pytest.mark.parametrize("stage", ["tilt", "roll", "yaw_tilt"])
def test_tilt_heading_aims_the_tilt_axis_and_tips_both_ways(stage: str) -> None:
    gen = torch.Generator().manual_seed(8)
    current = quat.random_uniform(300, gen)
    level = GoalLevel(stage, 1.0, 0.2, tilt_heading=0.5, tilt_heading_spread=0.3)
    goals = torch.stack([sample_goal_near(q, level, gen) for q in current])
    turn = quat.difference(goals, current)
    if stage == "yaw_tilt":  # goal = tilt * yaw * current: the tilt is turn's swing part
        z = torch.tensor([[0.0, 0.0, 1.0]]).expand(300, 3)
        down_goal, down_cur = quat.rotate(turn, z), z
        axis = torch.linalg.cross(down_cur, down_goal)
    else:
        axis = turn[:, :3]
    axis = axis[axis.norm(dim=1) > 1e-3]  # (yaw_tilt draws tilts from 0 up)
    axis = axis / axis.norm(dim=1, keepdim=True)
    heading = torch.atan2(axis[:, 1], axis[:, 0])
    # the axis lies within the spread of 0.5 rad or of the opposite heading (a negative turn)
    off = torch.remainder(heading - 0.5 + math.pi / 2, math.pi) - math.pi / 2
    assert float(off.abs().max()) < 0.3 + 1e-3
    assert float((heading - 0.5).cos().min()) < -0.9 < 0.9 < float((heading - 0.5).cos().max())


def test_tilt_heading_travels_with_the_level() -> None:
    c = _curriculum(stages=["tilt"], tilt_heading=-1.0, tilt_heading_spread=0.2)
    assert (c.level.tilt_heading, c.level.tilt_heading_spread) == (-1.0, 0.2)
    assert GoalLevel.from_json(c.level.to_json()) == c.level
    old = {"stage": "tilt", "max_angle": 0.4, "min_angle": 0.2, "tolerance": None}
    assert GoalLevel.from_json(old).tilt_heading is None  # levels saved before the option


def test_yaw_tilt_goals_yaw_freely_and_tilt_at_most_max_angle() -> None:
    gen = torch.Generator().manual_seed(6)
    current = quat.random_uniform(300, gen)
    goals = torch.stack([sample_goal_near(q, GoalLevel("yaw_tilt", 0.5, 0.2), gen)
                         for q in current])
    up = torch.tensor([[0.0, 0.0, 1.0]]).expand(300, 3)
    # the tilt: how far the body axis that points up now points off the vertical at the goal
    body_up = quat.rotate(quat.conjugate(current), up)
    goal_up = quat.rotate(goals, body_up)
    tilt = torch.acos(goal_up[:, 2].clamp(-1.0, 1.0))
    assert float(tilt.max()) <= 0.5 + 1e-4 and float(tilt.max()) > 0.4
    d = quat.rotation_distance(current, goals)
    assert float(d.max()) > 2.5  # yaws at any angle, unlike the tilt's band


def test_positive_yaw_goals_lie_counter_clockwise_of_the_object() -> None:
    gen = torch.Generator().manual_seed(5)
    current = quat.random_uniform(200, gen)
    for direction, expect_negative in (("positive", False), ("both", True)):
        level = GoalLevel("yaw", 2.0, 0.2, yaw_direction=direction)
        goals = torch.stack([sample_goal_near(q, level, gen) for q in current])
        # the world-frame rotation from the object to its goal, as a signed angle about z
        rot = quat.difference(goals, current)  # goal * conj(current)
        angle = 2.0 * torch.atan2(rot[:, 2], rot[:, 3])
        angle = torch.remainder(angle + math.pi, 2 * math.pi) - math.pi
        assert float(angle.abs().min()) >= 0.2 - 1e-4 and float(angle.abs().max()) <= 2.0 + 1e-4
        assert bool((angle < 0).any()) == expect_negative
        assert bool((angle > 0).all()) != expect_negative
    # the level travels to the workers as JSON with its direction
    level = GoalLevel("yaw", 1.0, 0.2, 0.3, "positive")
    assert GoalLevel.from_json(level.to_json()) == level
    assert GoalCurriculum(GoalCurriculumOptions(enabled=True, yaw_direction="positive")
                          ).level.yaw_direction == "positive"


def test_face_down_goals_are_quarter_turns_onto_another_face() -> None:
    gen = torch.Generator().manual_seed(5)
    level = GoalLevel("face_down", 0.0 + 1e-9, 0.0)
    current = torch.stack([resting_orientation(gen) for _ in range(50)])
    goals = torch.stack([sample_goal_near(q, level, gen) for q in current])
    assert torch.allclose(quat.rotation_distance(current, goals),
                          torch.full((50,), math.pi / 2), atol=1e-4)
    # the goal still has a body axis pointing straight down: the object rests on a face
    down = torch.tensor([[0.0, 0.0, -1.0]]).expand(50, 3)
    body_down = quat.rotate(quat.conjugate(goals), down)
    assert torch.allclose(body_down.abs().max(dim=-1).values, torch.ones(50), atol=1e-4)


@pytest.mark.parametrize("stage, widest", [("any", math.pi), ("faces", MAX_REST_TILT + 1e-6)])
def test_widest_levels_are_uniform_on_so3(stage: str, widest: float) -> None:
    gen = torch.Generator().manual_seed(6)
    level = GoalLevel(stage, widest, 0.2 if stage == "any" else 0.0)
    current = quat.identity(1)[0]
    goals = torch.stack([sample_goal_near(current, level, gen) for _ in range(4000)])
    # under the uniform distribution on SO(3) the angle's mean is pi/2 + 2/pi = 2.207
    mean = float(quat.rotation_distance(current.expand(4000, 4), goals).mean())
    assert abs(mean - (math.pi / 2 + 2 / math.pi)) < 0.03

def test_resting_orientations_have_a_body_axis_straight_down_and_cover_six_faces() -> None:
    gen = torch.Generator().manual_seed(7)
    qs = torch.stack([resting_orientation(gen) for _ in range(600)])
    down = quat.rotate(quat.conjugate(qs), torch.tensor([[0.0, 0.0, -1.0]]).expand(600, 3))
    assert torch.allclose(down.abs().max(dim=-1).values, torch.ones(600), atol=1e-5)
    faces = {tuple(int(v) for v in row) for row in down.round()}
    assert len(faces) == 6


def _task(**kw: object) -> InHandTask:
    return InHandTask(InHandTaskOptions(**kw), [-1.0] * 3, [1.0] * 3, 3, [0.0, 0.0, 0.0])


def test_sample_goal_never_hands_out_a_reached_goal() -> None:
    task = _task(goal_mode="vertical", success_tolerance=0.4)
    gen = torch.Generator().manual_seed(8)
    current = quat.identity(1)[0]
    goals = torch.stack([task.sample_goal(current, None, gen) for _ in range(500)])
    assert float(quat.rotation_distance(current.expand(500, 4), goals).min()) > 0.4


def test_sample_goal_without_a_level_draws_as_goal_mode_does() -> None:
    task = _task()
    a, b = torch.Generator().manual_seed(9), torch.Generator().manual_seed(9)
    current = torch.tensor([0.0, 0.0, 0.0, 1.0])
    for _ in range(20):
        assert torch.equal(task.sample_goal(current, None, a), task.sample_orientations(1, b)[0])


def test_action_rate_term_weighs_the_change_from_the_previous_action() -> None:
    base, rated = _task(), _task(action_rate_scale=-0.5)
    layout = base.layout
    state = torch.zeros(1, layout.size)
    state[0, layout.slice("object_quat")] = torch.tensor([0.0, 0.0, 0.0, 1.0])
    state[0, layout.slice("prev_action")] = torch.tensor([0.5, 0.0, -0.5])
    action = torch.tensor([[0.0, 0.0, 0.5]])
    goal = torch.tensor([[0.0, 0.0, 0.0, 1.0]])
    gap = float(rated.reward(state, action, state, goal) - base.reward(state, action, state, goal))
    assert gap == pytest.approx(-0.5 * (0.25 + 0.0 + 1.0))


def test_progress_term_pays_the_rotation_closed_and_nets_nothing_back_and_forth() -> None:
    base, shaped = _task(), _task(progress_scale=20.0)
    layout = base.layout
    q = layout.slice("object_quat")
    goal = torch.tensor([[0.0, 0.0, 0.0, 1.0]])
    far, near = torch.zeros(1, layout.size), torch.zeros(1, layout.size)
    far[0, q] = quat.from_axis_angle(torch.tensor([[0.0, 0.0, 1.0]]), torch.tensor([1.0]))[0]
    near[0, q] = quat.from_axis_angle(torch.tensor([[0.0, 0.0, 1.0]]), torch.tensor([0.7]))[0]
    action = torch.zeros(1, base.action_size)

    def extra(s: torch.Tensor, s2: torch.Tensor) -> float:
        return float(shaped.reward(s, action, s2, goal) - base.reward(s, action, s2, goal))

    assert extra(far, near) == pytest.approx(20.0 * 0.3, abs=1e-4)
    assert extra(near, far) == pytest.approx(-20.0 * 0.3, abs=1e-4)
    assert extra(far, near) + extra(near, far) == pytest.approx(0.0, abs=1e-5)


def test_tolerance_tightens_at_each_promotion_down_to_the_tasks() -> None:
    cur = GoalCurriculum(GoalCurriculumOptions(enabled=True, window=2, promote_at=0.5,
                                               start_tolerance=0.3, tolerance_decay=0.5),
                         task_tolerance=0.1)
    assert cur.level.tolerance == 0.3 and cur.metrics()["curriculum_tolerance"] == 0.3
    assert cur.record(2, 0)
    assert cur.level.tolerance == pytest.approx(0.15)
    assert cur.record(2, 0)  # 0.075 would pass the task's 0.1: the task's from now on
    assert cur.level.tolerance is None and cur.metrics()["curriculum_tolerance"] == 0.1
    again = GoalCurriculum(cur.options, task_tolerance=0.1)
    again.load_state_dict(cur.state_dict())
    assert again.level == cur.level
    level = GoalLevel.from_json(cur.level.to_json())
    assert level == cur.level


def test_tolerance_tightens_on_the_widest_goals_too() -> None:
    """A tolerance schedule over the task's own goals (the last stage at pi from the
    start) still tightens at each promotion, then stops: the stage never runs past the
    last one."""
    cur = GoalCurriculum(GoalCurriculumOptions(enabled=True, stages=["any"],
                                               start_angle=math.pi, window=2,
                                               promote_at=0.5, start_tolerance=0.4,
                                               tolerance_decay=0.5),
                         task_tolerance=0.1)
    assert not cur.finished
    assert cur.record(2, 0)
    assert cur.level.tolerance == pytest.approx(0.2)
    assert cur.record(2, 0)
    assert cur.level.tolerance is None and cur.finished
    assert not cur.record(2, 0)
    assert (cur.level.stage, cur.level.max_angle) == ("any", math.pi)


def test_start_tolerance_must_be_below_start_angle() -> None:
    with pytest.raises(ValueError, match="start_tolerance"):
        GoalCurriculumOptions(start_tolerance=0.5, start_angle=0.4)


def test_vertical_goals_keep_the_face_the_object_rests_on() -> None:
    """A cube resting on a side face gets yaw goals on that face: the same body axis
    points down in the goal as in the object, at a uniform yaw."""
    task = _task(goal_mode="vertical")
    gen = torch.Generator().manual_seed(3)
    down = torch.tensor([0.0, 0.0, -1.0])
    for _ in range(20):
        current = resting_orientation(gen)
        goals = torch.stack([task.sample_goal(current, None, gen) for _ in range(50)])
        # the body axis that points down in `current`, seen from each goal
        body_down = quat.rotate(quat.conjugate(current).reshape(1, 4), down.reshape(1, 3))
        world = quat.rotate(goals, body_down.expand(50, 3))
        torch.testing.assert_close(world, down.expand(50, 3), atol=1e-5, rtol=0)
        angles = quat.rotation_distance(current.expand(50, 4), goals)
        assert float(angles.max()) > 2.0


def test_roll_goals_are_tilt_goals_scored_without_the_yaw() -> None:
    a, b = torch.Generator().manual_seed(12), torch.Generator().manual_seed(12)
    current = quat.random_uniform(1, torch.Generator().manual_seed(1))[0]
    for _ in range(10):  # the same draws as tilt
        assert torch.equal(sample_goal_near(current, GoalLevel("roll", 1.0, 0.2), a),
                           sample_goal_near(current, GoalLevel("tilt", 1.0, 0.2), b))
    assert GoalLevel("roll", 1.0, 0.2).goal_metric == "tilt"
    assert GoalLevel("tilt", 1.0, 0.2).goal_metric is None  # the task's own


def test_the_tilt_metric_scores_a_yawed_object_as_at_its_goal() -> None:
    full, tilt = _task(), _task(goal_metric="tilt")
    layout = full.layout
    state = torch.zeros(1, layout.size)
    state[0, layout.slice("object_quat")] = quat.from_axis_angle(
        torch.tensor([[0.0, 0.0, 1.0]]), torch.tensor([1.2]))[0]  # yawed 1.2 rad off
    goal = torch.tensor([[0.0, 0.0, 0.0, 1.0]])
    assert bool(tilt.success(state, goal)[0]) and not bool(full.success(state, goal)[0])
    action = torch.zeros(1, full.action_size)
    gap = float(tilt.reward(state, action, state, goal) - full.reward(state, action, state, goal))
    # 1/(0 + 0.1) + the 250 bonus against 1/(1.2 + 0.1)
    assert gap == pytest.approx(10.0 + 250.0 - 1.0 / 1.3, abs=1e-3)


def test_faces_goals_lie_near_a_face_with_every_face_down() -> None:
    from lookahead_cli.task.curriculum import face_up

    gen = torch.Generator().manual_seed(8)
    level = GoalLevel("faces", 0.3, 0.2)
    current = quat.random_uniform(600, gen)
    goals = torch.stack([sample_goal_near(q, level, gen) for q in current])
    assert float(face_up(goals.double())[1].max()) <= 0.3 + 1e-4
    assert float(quat.rotation_distance(current, goals).min()) >= 0.2 - 1e-4
    # whatever the object's orientation: each of the six half-axes ends up down
    down = quat.rotate(quat.conjugate(goals), torch.tensor([[0.0, 0.0, -1.0]]).expand(600, 3))
    axis = down.abs().argmax(dim=-1) * 2 + (down.gather(1, down.abs().argmax(-1, keepdim=True))
                                          [:, 0] > 0).long()
    counts = torch.bincount(axis, minlength=6)
    assert int(counts.min()) > 60  # 100 each on average
    # a resting pose is 0 from a face; a body diagonal pointing down is the farthest
    assert float(face_up(resting_orientation(gen).double())[1]) < 1e-3
    diag = quat.from_axis_angle(torch.tensor([[1.0, -1.0, 0.0]]) / math.sqrt(2.0),
                                torch.tensor([MAX_REST_TILT]))
    assert abs(float(face_up(diag.double())[1][0]) - MAX_REST_TILT) < 1e-5


def test_faces_falls_back_to_a_tilted_rest_when_no_draw_qualifies() -> None:
    from lookahead_cli.task.curriculum import face_up

    gen = torch.Generator().manual_seed(10)
    level = GoalLevel("faces", 1e-4, 0.0)  # no uniform draw lies this close to a face
    goals = torch.stack([sample_goal_near(quat.identity(1)[0], level, gen) for _ in range(20)])
    assert float(face_up(goals.double())[1].max()) <= 1e-3


def test_a_task_share_mixes_the_tasks_own_goals_into_the_levels() -> None:
    task = _task(goal_mode="any")
    current = quat.random_uniform(1, torch.Generator().manual_seed(3))[0]
    gen = torch.Generator().manual_seed(0)
    level = GoalLevel("any", 0.5, 0.2, task_share=0.3)
    goals = torch.stack([task.sample_goal(current, level, gen) for _ in range(2000)])
    dist = quat.rotation_distance(current.expand(2000, 4), goals)
    far = float((dist > 0.5 + 1e-4).float().mean())
    # uniform goals lie beyond 0.5 rad 98.6% of the time: about 0.3 x 0.986 of all
    assert 0.25 < far < 0.34
    assert bool((dist > 0.2 - 1e-4).all())  # no goal reached when drawn
    plain = GoalLevel("any", 0.5, 0.2)
    a, b = torch.Generator().manual_seed(5), torch.Generator().manual_seed(5)
    # without a share, the draws are those of the level alone (old runs replay exactly)
    assert torch.equal(task.sample_goal(current, plain, a), sample_goal_near(current, plain, b))
    assert GoalLevel.from_json(level.to_json()) == level
    options = GoalCurriculumOptions(enabled=True, stages=["any"], task_goal_share=0.3)
    assert GoalCurriculum(options).level.task_share == 0.3


# ------------------------------------------------------- the simulator-option schedule


def _scheduled(**kw: object) -> GoalCurriculum:
    schedule = {"option": "rounding", "values": [0.5, 0.25, 0.0], "window": 4,
                "promote_at": 0.5, **kw}
    return _curriculum(stages=["any"], start_angle=math.pi, schedule=schedule)


def test_the_schedule_steps_on_a_full_window_and_back_below_demote_at() -> None:
    c = _scheduled(demote_at=0.2)
    assert c.level.sim_options == (("rounding", 0.5),)
    assert not c.record(reached=1, abandoned=2)  # window not full
    assert not c.record(reached=0, abandoned=1)  # full, share 0.25: between the bars
    assert c.record(reached=3, abandoned=1)  # last 4: share 0.75 -> the next value
    assert c.level.sim_options == (("rounding", 0.25),) and c.schedule_promotions == 1
    assert math.isnan(c.schedule_share)  # the window restarts
    assert c.record(reached=0, abandoned=4)  # share 0 < 0.2: back
    assert c.level.sim_options == (("rounding", 0.5),) and c.schedule_demotions == 1
    assert not c.record(reached=0, abandoned=4)  # not below the first value
    assert c.metrics()["curriculum_rounding"] == 0.5
    assert not c.finished  # it may go back, so it never finishes


def test_the_schedule_waits_for_the_goal_stages_and_finishes_at_its_last_value() -> None:
    c = _curriculum(stages=["yaw"], window=2, promote_at=1.0, start_angle=3.0,
                    angle_step=1.0, schedule={"option": "rounding", "values": [0.4, 0.0],
                                              "window": 2, "promote_at": 0.5})
    assert c.record(2, 0) and c.level.max_angle == pytest.approx(math.pi)
    assert c.level.sim_options == (("rounding", 0.4),)  # goals done, the schedule next
    assert not c.record(1, 0)
    assert c.record(1, 0) and c.level.sim_options == (("rounding", 0.0),)
    assert c.finished and not c.record(2, 0)


def test_the_schedule_state_round_trips_and_old_states_start_it_at_its_first_value() -> None:
    a = _scheduled()
    for reached, abandoned in [(3, 1), (1, 2), (2, 0)]:
        a.record(reached, abandoned)
    b = _scheduled()
    b.load_state_dict(a.state_dict())
    assert b.state_dict() == a.state_dict() and b.level == a.level
    old = {k: v for k, v in a.state_dict().items() if not k.startswith("schedule")}
    c = _scheduled()
    c.load_state_dict(old)
    assert c.schedule_index == 0
    bad = {**a.state_dict(), "schedule_index": 7}
    with pytest.raises(ValueError, match="schedule value 7"):
        _scheduled().load_state_dict(bad)


def test_a_schedule_needs_values_an_option_and_the_curriculum() -> None:
    with pytest.raises(ValueError, match="values is empty"):
        GoalCurriculumOptions(enabled=True, schedule={"option": "rounding"})
    with pytest.raises(ValueError, match="needs curriculum.schedule.option"):
        GoalCurriculumOptions(enabled=True, schedule={"values": [0.5]})
    with pytest.raises(ValueError, match="needs curriculum.enabled"):
        GoalCurriculumOptions(schedule={"option": "rounding", "values": [0.5]})
    with pytest.raises(ValueError, match="demote_at"):
        GoalCurriculumOptions(enabled=True, schedule={"option": "rounding", "values": [0.5],
                                                      "promote_at": 0.3, "demote_at": 0.3})


def test_a_level_carries_its_simulator_options_through_json() -> None:
    level = _scheduled().level
    assert GoalLevel.from_json(level.to_json()) == level
    assert GoalLevel.from_json({"stage": "yaw", "max_angle": 1.0, "min_angle": 0.2}
                               ).sim_options == ()


def test_pi_written_to_five_places_is_the_widest() -> None:
    c = _scheduled()
    c2 = _curriculum(stages=["any"], start_angle=3.14159,
                     schedule={"option": "rounding", "values": [0.5, 0.0], "window": 1})
    assert c2.record(1, 0) and c2.level.sim_options == (("rounding", 0.0),)
    assert c.level.max_angle == pytest.approx(math.pi)


def test_a_review_share_offers_the_values_before_the_current_one() -> None:
    c = _scheduled(review_share=0.5, window=1)
    assert c.level.sim_review == () and c.level.review_share == 0.5
    assert c.record(1, 0) and c.record(1, 0)
    assert c.level.sim_options == (("rounding", 0.0),)
    assert c.level.sim_review == ((("rounding", 0.5),), (("rounding", 0.25),))
    assert GoalLevel.from_json(c.level.to_json()) == c.level
    assert _scheduled().level.sim_review == ()  # none without a review share
