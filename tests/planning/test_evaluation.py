"""Evaluation loop, summaries and statistics on the fake point environment."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from lookahead_cli.contracts import StepResult, VectorEnv
from lookahead_cli.evaluation import (
    EpisodeResult,
    PlannerController,
    PolicyController,
    evaluate,
    paired_gain,
    record_episode,
    seconds_per_step,
    side_by_side,
    summarize,
)
from lookahead_cli.metrics import mean_ci95, rows_csv, rows_markdown, t_quantile
from lookahead_cli.planning.lookahead import LookaheadPlanner
from tests.fakes.point import GaussianPolicy, PointDynamics, PointEnv, PointTask

CPU = torch.device("cpu")


class Recorder(PolicyController):
    """A policy controller that remembers the states it saw at the start of each wave."""

    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        self.first_states: list[np.ndarray] = []
        self._fresh = False

    def reset(self):
        self._fresh = True

    def act(self, state, goal):
        if self._fresh:
            self.first_states.append(torch.cat([state, goal], 1).numpy().copy())
            self._fresh = False
        return super().act(state, goal)


def planner(policy, seed=0, n=128):
    return LookaheadPlanner(PointTask(2), policy, PointDynamics(2), horizon=2,
                            trajectories=n, elites=2, gamma=0.99, bootstrap="after_horizon",
                            autocast="none", device=CPU, seed=seed)


def test_waves_give_every_controller_the_same_starts():
    env = PointEnv(num_envs=3, max_episode_steps=12)
    weak = Recorder(env.task, GaussianPolicy(2, gain=0.1))
    strong = Recorder(env.task, GaussianPolicy(2, gain=0.8))
    a = evaluate(env, weak, episodes=7, seed=5, device=CPU)
    seeds_a = list(env.reset_seeds)
    env.reset_seeds.clear()
    b = evaluate(env, strong, episodes=7, seed=5, device=CPU)
    assert env.reset_seeds == seeds_a == [5, 8, 11]
    assert [s.episode for s in a] == list(range(7)) == [s.episode for s in b]
    for x, y in zip(weak.first_states, strong.first_states):
        np.testing.assert_array_equal(x, y)
    # The last wave plays only one copy: 7 = 3 + 3 + 1.
    assert weak.first_states[-1].shape[0] == 1
    assert all(1 <= s.length <= 12 for s in a + b)


def test_episode_totals_match_a_hand_rolled_episode():
    env = PointEnv(num_envs=1, max_episode_steps=9)
    policy = GaussianPolicy(2, gain=0.4)
    (stats,) = evaluate(env, PolicyController(env.task, policy), episodes=1, seed=2,
                        device=CPU)
    ref = PointEnv(num_envs=1, max_episode_steps=9)
    state, goal = ref.reset(seed=2)
    total, successes, steps = 0.0, 0, 0
    while True:
        obs = ref.task.observe(torch.as_tensor(state), torch.as_tensor(goal))
        res = ref.step(policy.act(obs, deterministic=True).numpy())
        total += float(res.reward[0])
        successes += int(res.info["success"][0])
        steps += 1
        if res.terminated[0] or res.truncated[0]:
            break
        state, goal = res.state, res.goal
    assert stats.length == steps == 9 and stats.successes == successes
    assert math.isclose(stats.total_reward, total, rel_tol=1e-6)
    assert math.isclose(stats.average_reward, total / steps, rel_tol=1e-6)


def test_planner_beats_a_poor_policy_on_the_same_starts():
    env = PointEnv(num_envs=4, max_episode_steps=15)
    policy = GaussianPolicy(2, gain=0.15, std=0.6, value_weight=1.0)
    ppo = evaluate(env, PolicyController(env.task, policy), episodes=8, seed=0, device=CPU)
    mpc = evaluate(env, PlannerController(planner(policy)), episodes=8, seed=0, device=CPU)
    row_ppo = summarize(ppo, method="ppo", max_episode_steps=15)
    row_mpc = summarize(mpc, method="ppo-mpc", max_episode_steps=15)
    assert row_mpc["average_reward"]["mean"] > row_ppo["average_reward"]["mean"]
    assert row_mpc["consecutive_successes"] > row_ppo["consecutive_successes"]
    gain = paired_gain(ppo, mpc)
    assert gain["episodes"] == 8 and gain["average_reward_difference"]["mean"] > 0
    # Determinism: the same seeds give the same episodes again.
    again = evaluate(env, PlannerController(planner(policy)), episodes=8, seed=0, device=CPU)
    assert again == mpc


def test_summary_row_and_timesteps_per_success():
    stats = [EpisodeResult(i, 0, i, total_reward=float(10 * (i + 1)), length=10,
                          successes=s, fell=(i == 0)) for i, s in enumerate([2, 3, 4, 3])]
    row = summarize(stats, method="ppo-mpc", max_episode_steps=600, seconds_per_step=0.01,
                    object="cube", actuation="full")
    avg = [1.0, 2.0, 3.0, 4.0]
    half = t_quantile(0.975, 3) * np.std(avg, ddof=1) / 2.0
    assert row["object"] == "cube" and row["episodes"] == 4
    assert row["average_reward"]["mean"] == pytest.approx(2.5)
    assert row["average_reward"]["ci95"] == pytest.approx([2.5 - half, 2.5 + half])
    assert row["consecutive_successes"] == pytest.approx(3.0)
    assert row["timesteps_per_success"] == pytest.approx(200.0)
    assert row["runtime_per_success_s"] == pytest.approx(2.0)
    assert row["fall_rate"] == pytest.approx(0.25)
    none = summarize([EpisodeResult(0, 0, 0, -5.0, 600, 0, False)], method="ppo",
                     max_episode_steps=600, seconds_per_step=0.01)
    assert none["timesteps_per_success"] is None and none["runtime_per_success_s"] is None
    assert none["average_reward"]["ci95"] == [None, None]
    md = rows_markdown([row, none])
    assert "2.500 ± " in md and "| inf |" in md
    csv = rows_csv([row, none]).splitlines()
    assert csv[0].startswith("method,object,actuation,episodes,average_reward_mean")
    assert csv[1].startswith("ppo-mpc,cube,full,4,2.5,")


def test_summary_median_is_not_moved_by_one_outlier():
    rewards = [0.2, 0.3, 0.25, 0.22, 9.66 * 10]  # one early success: a huge average
    stats = [EpisodeResult(i, 0, i, total_reward=r * 10, length=10, successes=0, fell=False)
             for i, r in enumerate(rewards)]
    cell = summarize(stats, method="ppo-mpc", max_episode_steps=600)["average_reward"]
    assert cell["median"] == pytest.approx(0.25)
    assert cell["mean"] == pytest.approx(np.mean(rewards))


def test_t_quantile_matches_known_values():
    # Two-sided 95% critical values of Student's t (standard tables).
    for df, value in [(1, 12.706), (2, 4.303), (5, 2.571), (10, 2.228), (30, 2.042),
                      (120, 1.980)]:
        assert t_quantile(0.975, df) == pytest.approx(value, abs=1e-3)
    assert t_quantile(0.975, 1e6) == pytest.approx(1.95996, abs=1e-4)
    assert t_quantile(0.025, 7) == pytest.approx(-t_quantile(0.975, 7))
    scipy_stats = pytest.importorskip("scipy.stats")
    for df in (1, 3, 9, 57):
        for p in (0.6, 0.9, 0.975, 0.995):
            assert t_quantile(p, df) == pytest.approx(scipy_stats.t.ppf(p, df), rel=1e-8)
    mean, lo, hi = mean_ci95([1.0, 2.0, 3.0])
    assert mean == 2.0 and hi - mean == pytest.approx(mean - lo)
    assert hi - mean == pytest.approx(4.302652729911275 / math.sqrt(3))


def test_timing_and_video_helpers():
    env = PointEnv(num_envs=1, max_episode_steps=6)
    ctrl = PolicyController(env.task, GaussianPolicy(2, gain=0.3))
    total, act = seconds_per_step(env, ctrl, steps=5, seed=0, device=CPU)
    assert total >= act > 0
    frames = record_episode(env, ctrl, seed=1, device=CPU, width=16, height=8)
    assert len(frames) == 6 and frames[0].shape == (8, 16, 3)
    other = record_episode(env, ctrl, seed=1, device=CPU, width=16, height=8, max_steps=3)
    both = side_by_side(frames, other)
    assert len(both) == 6 and both[0].shape == (8, 32, 3)
    np.testing.assert_array_equal(both[-1][:, 16:], other[-1])


class _ApproachTask:
    """A task whose one state value is the distance (rad) to the goal."""

    action_size = 1

    def rotation_distance(self, state, goal):
        return state[:, 0]

    def goal_distance(self, state):
        return torch.zeros(len(state))


class _ApproachEnv(VectorEnv):
    """Two copies that walk through fixed distances to their goal, four steps an
    episode: copy 0 closes to 0.3 rad and backs off, copy 1 reaches its goal (0.05 rad,
    under a 0.1 tolerance) on the last step."""

    num_envs, max_episode_steps, control_dt = 2, 4, 0.1
    PATHS = np.array([[0.6, 0.3, 0.5, 0.7], [0.8, 0.4, 0.2, 0.05]], dtype=np.float32)

    def __init__(self):
        self.task = _ApproachTask()
        self.t = 0

    def reset(self, seed=None):
        self.t = 0
        return np.ones((2, 1), np.float32), np.zeros((2, 1), np.float32)

    def step(self, action):
        d = self.PATHS[:, self.t].reshape(2, 1)
        self.t += 1
        end = np.full(2, self.t >= 4)
        info = {"final_state": d.copy(), "success": d[:, 0] < 0.1}
        return StepResult(d.copy(), np.zeros((2, 1), np.float32), np.zeros(2, np.float32),
                          np.zeros(2, bool), end, info)


class _Still(PolicyController):
    def __init__(self):
        pass

    def act(self, state, goal):
        return torch.zeros(len(state), 1)


def test_the_closest_approach_is_to_the_last_goal_and_zero_after_a_success():
    """Evaluation records, per episode, how near it came to the goal it did not reach."""
    stats = evaluate(_ApproachEnv(), _Still(), episodes=2, seed=0, device=CPU)
    assert [s.closest for s in stats] == pytest.approx([0.3, 0.0])
    row = summarize(stats, method="ppo", max_episode_steps=4)
    assert row["closest_approach"]["median"] == pytest.approx(0.15)
    # a task without the capability has none
    assert summarize([EpisodeResult(0, 0, 0, 1.0, 4, 0, False)], method="ppo",
                     max_episode_steps=4)["closest_approach"] is None
