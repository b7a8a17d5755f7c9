"""The in-hand task: layout, observation, reward terms, success and fall."""

from __future__ import annotations

import math

import pytest
import torch

from lookahead_cli.errors import UserError
from lookahead_cli.task import quat
from lookahead_cli.task.inhand import InHandTask, InHandTaskOptions

LOWER = [-0.7854, -0.6] + [0.0] * 15
UPPER = [0.7854, 0.7854, 0.8, 1.57, 0.4] + [1.57, 1.57, 1.0] * 4
SPAWN = [0.05, 0.0, 0.4]
UNDER_MAP = [0, 1, 2, 2, 2, 3, 3, 3, 4, 4, 4, 5, 5, 5, 5, 5, 5]


def full_task(**kw) -> InHandTask:
    return InHandTask(InHandTaskOptions(**kw), LOWER, UPPER, 17, SPAWN)


def make_state(task: InHandTask, n: int, pos=None, q=None) -> torch.Tensor:
    s = torch.zeros(n, task.layout.size)
    sl = task.layout.slices()
    s[:, sl["object_pos"]] = torch.tensor(SPAWN if pos is None else pos)
    s[:, sl["object_quat"]] = torch.tensor([0.0, 0.0, 0.0, 1.0]) if q is None else q
    return s


def test_layout_sizes_and_names() -> None:
    full = full_task()
    assert full.layout.size == 61 and full.action_size == 17
    assert full.layout.names == ("joint_pos", "joint_vel", "object_pos", "object_quat",
                                 "object_linvel", "prev_action")
    assert full.obs_size == 69 and full.goal_size == 4
    under = InHandTask(InHandTaskOptions(), LOWER, UPPER, 6, SPAWN, UNDER_MAP)
    assert under.layout.size == 50 and under.obs_size == 58
    ang = full_task(include_angular_velocity=True)
    assert ang.layout.size == 64 and ang.layout.slice("object_angvel") == slice(44, 47)
    assert ang.layout.slice("prev_action") == slice(47, 64)


def test_bad_construction_is_a_user_error() -> None:
    with pytest.raises(UserError):
        InHandTask(InHandTaskOptions(), LOWER, UPPER, 6, SPAWN)
    with pytest.raises(UserError):
        InHandTask(InHandTaskOptions(), LOWER, UPPER[:3], 17, SPAWN)
    with pytest.raises(UserError):
        InHandTask(InHandTaskOptions(), LOWER, UPPER, 6, SPAWN, [7] * 17)


def test_observe_appends_goal_and_difference() -> None:
    task = full_task()
    q = quat.from_axis_angle(torch.tensor([0.0, 0.0, 1.0]), torch.tensor(0.5)).expand(3, 4)
    state = make_state(task, 3, q=q)
    goal = quat.identity(3)
    obs = task.observe(state, goal)
    assert obs.shape == (3, 69)
    torch.testing.assert_close(obs[:, :61], state)
    torch.testing.assert_close(obs[:, 61:65], goal)
    torch.testing.assert_close(obs[:, 65:69], q)
    # the difference is canonical: -q gives the same observation tail
    state[:, 37:41] = -q
    torch.testing.assert_close(task.observe(state, goal)[:, 65:69], q)


def test_reward_terms_by_hand() -> None:
    o = InHandTaskOptions()
    task = full_task()
    angle = 1.0
    q = quat.from_axis_angle(torch.tensor([1.0, 0.0, 0.0]), torch.tensor(angle)).unsqueeze(0)
    pos = [SPAWN[0] + 0.03, SPAWN[1], SPAWN[2] + 0.04]  # 5 cm away
    nxt = make_state(task, 1, pos=pos, q=q)
    state = make_state(task, 1)
    state[:, :17] = 0.2
    action = torch.full((1, 17), 0.5)
    goal = quat.identity(1)
    targets = torch.tensor(LOWER) + 0.75 * (torch.tensor(UPPER) - torch.tensor(LOWER))
    expected = (
        o.dist_scale * 0.05
        + o.rot_scale / (angle + o.rot_eps)
        + o.action_penalty_scale * 17 * 0.25
        + o.action_smoothing_scale * float(((targets - 0.2) ** 2).sum())
    )
    r = task.reward(state, action, nxt, goal)
    assert float(r) == pytest.approx(expected, rel=1e-5)


def test_success_bonus_and_fall_penalty() -> None:
    o = InHandTaskOptions()
    task = full_task()
    goal = quat.identity(2)
    small = quat.from_axis_angle(torch.tensor([0.0, 1.0, 0.0]), torch.tensor(0.05)).expand(2, 4)
    at_goal = make_state(task, 2, q=small)
    assert task.success(at_goal, goal).tolist() == [True, True]
    state = make_state(task, 2)
    action = torch.zeros(2, 17)
    r_goal = task.reward(state, action, at_goal, goal)
    far = make_state(task, 2, q=quat.from_axis_angle(torch.tensor([0.0, 1.0, 0.0]),
                                                      torch.tensor(0.2)).expand(2, 4))
    r_far = task.reward(state, action, far, goal)
    bonus = r_goal - r_far - (1 / (0.05 + o.rot_eps) - 1 / (0.2 + o.rot_eps))
    torch.testing.assert_close(bonus, torch.full((2,), o.reach_goal_bonus))
    # falling: a distance of fall_distance or more
    fell = make_state(task, 1, pos=[SPAWN[0], SPAWN[1], SPAWN[2] - o.fall_distance - 0.01])
    near = make_state(task, 1, pos=[SPAWN[0], SPAWN[1], SPAWN[2] - o.fall_distance + 0.01])
    assert task.fallen(torch.cat((fell, near))).tolist() == [True, False]
    r_fell = task.reward(state[:1], action[:1], fell, goal[:1])
    r_near = task.reward(state[:1], action[:1], near, goal[:1])
    diff = float(r_fell - r_near)
    assert diff == pytest.approx(o.fall_penalty + o.dist_scale * 0.02, abs=1e-4)


def test_double_cover_in_reward_and_success() -> None:
    task = full_task()
    g = torch.Generator().manual_seed(2)
    q = quat.random_uniform(8, g)
    s = make_state(task, 8, q=q)
    s_neg = make_state(task, 8, q=-q)
    a = torch.zeros(8, 17)
    torch.testing.assert_close(task.reward(s, a, s, q), task.reward(s_neg, a, s_neg, q))
    assert bool(task.success(s_neg, q).all())


def test_under_actuated_targets_follow_the_map() -> None:
    task = InHandTask(InHandTaskOptions(), LOWER, UPPER, 6, SPAWN, UNDER_MAP)
    a = torch.tensor([[1.0, -1.0, 0.0, 1.0, -1.0, 0.0]])
    t = task.joint_targets(a)[0]
    assert t[0].item() == pytest.approx(0.7854)
    assert t[1].item() == pytest.approx(-0.6)
    assert t[2:5].tolist() == pytest.approx([0.4, 0.785, 0.2])
    assert t[5:8].tolist() == pytest.approx(UPPER[5:8])
    assert t[8:11].tolist() == pytest.approx([0.0, 0.0, 0.0])
    # actions outside [-1, 1] are clipped into the limits
    assert task.joint_targets(torch.full((1, 6), 5.0))[0].tolist() == pytest.approx(UPPER)


def test_follows_device_and_dtype_and_is_vectorized() -> None:
    task = full_task()
    n = 100_000
    g = torch.Generator().manual_seed(0)
    s = torch.randn(n, 61, generator=g, dtype=torch.float64)
    s2 = torch.randn(n, 61, generator=g, dtype=torch.float64)
    a = torch.rand(n, 17, generator=g, dtype=torch.float64) * 2 - 1
    goal = quat.random_uniform(n, g, dtype=torch.float64)
    r64 = task.reward(s, a, s2, goal)
    r32 = task.reward(s.float(), a.float(), s2.float(), goal.float())
    assert r64.dtype == torch.float64 and r32.dtype == torch.float32 and r64.shape == (n,)
    torch.testing.assert_close(r32.double(), r64, rtol=1e-4, atol=1e-3)
    # row-by-row equals batched
    rows = torch.stack([task.reward(s[i:i + 1], a[i:i + 1], s2[i:i + 1], goal[i:i + 1])[0]
                        for i in range(5)])
    torch.testing.assert_close(rows, r64[:5])
    if torch.cuda.is_available():  # pragma: no cover - no GPU in CI
        rc = task.reward(s.cuda(), a.cuda(), s2.cuda(), goal.cuda())
        assert rc.device.type == "cuda"


def test_vertical_mode_samples_yaw_only() -> None:
    task = full_task(goal_mode="vertical")
    q = task.sample_orientations(500, torch.Generator().manual_seed(1))
    assert q.shape == (500, 4) and q.dtype == torch.float32
    assert float(q[:, :2].abs().max()) < 1e-6
    up = quat.rotate(q, torch.tensor([0.0, 0.0, 1.0]).expand(500, 3))
    torch.testing.assert_close(up, torch.tensor([0.0, 0.0, 1.0]).expand(500, 3))
    _, angle = quat.to_axis_angle(q.double())
    assert float(angle.max()) > 0.9 * math.pi
    anyq = full_task().sample_orientations(500, torch.Generator().manual_seed(1))
    assert float(anyq[:, :2].abs().max()) > 0.5


def test_isaacgymenvs_mode_samples_a_turn_about_x_after_one_about_y() -> None:
    task = full_task(goal_mode="isaacgymenvs")
    q = task.sample_orientations(2000, torch.Generator().manual_seed(2))
    assert q.shape == (2000, 4) and q.dtype == torch.float32
    # rot_x(a) * rot_y(b) leaves the body y axis in the world's y-z plane (rot_y fixes
    # it, rot_x keeps it there); a uniform rotation almost never does.
    y = torch.tensor([0.0, 1.0, 0.0]).expand(2000, 3)
    assert float(quat.rotate(q, y)[:, 0].abs().max()) < 1e-5
    anyq = full_task().sample_orientations(2000, torch.Generator().manual_seed(2))
    assert float(quat.rotate(anyq, y)[:, 0].abs().max()) > 0.5
    # both angles span their whole range: the object's z axis points anywhere on the sphere
    z = quat.rotate(q, torch.tensor([0.0, 0.0, 1.0]).expand(2000, 3))
    assert float(z[:, 2].min()) < -0.99 and float(z[:, 2].max()) > 0.99
    assert float(z[:, 0].min()) < -0.99 and float(z[:, 0].max()) > 0.99


def test_setpoints_close_the_state_and_stay_out_of_observations() -> None:
    task = full_task(include_setpoints=True, target_moving_average=0.5)
    assert task.layout.names[-3:] == ("prev_action", "command", "servo_setpoint")
    assert task.layout.size == 61 + 17 + 17 and task.obs_size == 61 + 17 + 8
    state = make_state(task, 2)
    state[:, task.layout.slice("servo_setpoint")] = 7.0
    obs = task.observe(state, quat.identity(2))
    torch.testing.assert_close(obs[:, :78], state[:, :78])  # the setpoints left out
    assert not bool((obs == 7.0).any())
    with pytest.raises(UserError, match="include_setpoints: fully actuated hands only"):
        InHandTask(InHandTaskOptions(include_setpoints=True), LOWER, UPPER, 6, SPAWN,
                   UNDER_MAP)


def test_filtered_actions_add_the_command_to_the_state() -> None:
    assert not full_task().filters_actions
    for kw in ({"action_mode": "relative"}, {"target_moving_average": 0.5}):
        task = full_task(**kw)
        assert task.filters_actions
        assert task.layout.names[-2:] == ("prev_action", "command")
        assert task.layout.size == 61 + 17 and task.obs_size == 61 + 17 + 8


def test_relative_command_integrates_the_action_and_stays_in_range() -> None:
    task = full_task(action_mode="relative", relative_step=0.1)
    state = make_state(task, 2)
    cmd = task.layout.slice("command")
    state[:, cmd] = torch.tensor([0.5, 0.95]).repeat_interleave(17).reshape(2, 17) * 1.0
    action = torch.ones(2, 17)
    action[0, 0] = -1.0
    out = task.command(state, action)
    assert float(out[0, 0]) == pytest.approx(0.4)
    assert float(out[0, 1]) == pytest.approx(0.6)
    assert float(out[1].max()) == pytest.approx(1.0)  # 0.95 + 0.1 clipped


def test_moving_average_weighs_the_new_command() -> None:
    task = full_task(target_moving_average=0.25)
    state = make_state(task, 1)
    state[0, task.layout.slice("command")] = -1.0
    out = task.command(state, torch.ones(1, 17))
    assert torch.allclose(out, torch.full((1, 17), -1.0 + 0.25 * 2.0))
    both = full_task(action_mode="relative", relative_step=0.2, target_moving_average=0.5)
    state = make_state(both, 1)
    assert torch.allclose(both.command(state, torch.ones(1, 17)), torch.full((1, 17), 0.1))


def test_smoothing_term_reads_the_command_not_the_action() -> None:
    """With a relative command, a full action from a zero command asks for joints near
    mid-range, so the smoothing penalty stays small where the absolute one is large."""
    absolute, relative = full_task(), full_task(action_mode="relative")
    goal = torch.tensor([[0.0, 0.0, 0.0, 1.0]])
    action = torch.ones(1, 17)
    s_abs, s_rel = make_state(absolute, 1), make_state(relative, 1)
    off = absolute.options.model_copy(update={"action_smoothing_scale": 0.0})
    plain = InHandTask(off, LOWER, UPPER, 17, SPAWN)
    base = float(plain.reward(s_abs, action, s_abs, goal))
    pen_abs = float(absolute.reward(s_abs, action, s_abs, goal)) - base
    pen_rel = float(relative.reward(s_rel, action, s_rel, goal)) - base
    mid = (torch.tensor(LOWER) + torch.tensor(UPPER)) / 2
    step = 0.05 * (torch.tensor(UPPER) - torch.tensor(LOWER)) / 2
    assert pen_rel == pytest.approx(-0.01 * float(((mid + step) ** 2).sum()), rel=1e-4)
    assert pen_abs == pytest.approx(-0.01 * float((torch.tensor(UPPER) ** 2).sum()), rel=1e-4)
