"""The cross-entropy planner on the analytic point task: what it finds, how it holds and
replans its plan, and its options."""

from __future__ import annotations

import math

import pytest
import torch
from pydantic import ValidationError

from lookahead_cli.errors import UserError
from lookahead_cli.planning.cem import CEMPlanner
from lookahead_cli.planning.plugin import CEMOptions, CEMPlannerPlugin
from tests.fakes.point import STEP, GaussianPolicy, PointDynamics, PointTask


def make(policy=None, **kw) -> CEMPlanner:
    settings = dict(horizon=4, knots=2, population=256, elites=16, iterations=4,
                    init_std=0.8, min_std=0.01, smoothing=0.2, replan_every=2, init="zero",
                    gamma=1.0, bootstrap="none", device=torch.device("cpu"), seed=0)
    settings.update(kw)
    return CEMPlanner(PointTask(2), policy or GaussianPolicy(2), PointDynamics(2), **settings)


def point_states(pos: torch.Tensor) -> torch.Tensor:
    return torch.cat([pos, torch.zeros_like(pos)], dim=1)


def test_search_finds_the_analytic_optimum_and_beats_its_start():
    # Reward -|pos' - goal|^2 summed over 2 steps of one knot each: the best first knot
    # moves the point to the goal at once, a = (goal - pos) / STEP, the second holds it (0).
    pos = torch.tensor([[0.0, 0.0], [0.2, -0.1], [-0.3, 0.4]])
    goal = torch.tensor([[0.2, -0.3], [-0.1, 0.2], [-0.6, 0.1]])
    planner = make(horizon=2, knots=2, replan_every=1)
    knots, returns = planner.search(point_states(pos), goal)
    assert knots.shape == (3, 2, 2)
    best = ((goal - pos) / STEP).clamp(-1, 1)
    assert torch.allclose(knots[:, 0], best, atol=0.08), (knots[:, 0], best)
    assert torch.allclose(knots[:, 1], torch.zeros(3, 2), atol=0.08)
    # the search's return beats the zero plan it started from, which is a candidate
    zero = torch.zeros(3, 1, 2, 2)
    start = planner.rollout.evaluate_action_sequences(point_states(pos), goal, zero)[:, 0]
    assert (returns > start).all()


def test_actions_are_held_per_knot_and_replanned_every_few_steps():
    planner = make(horizon=6, knots=3, replan_every=4)
    calls = []
    search = planner.search

    def counting(state, goal):
        calls.append(1)
        return search(state, goal)

    planner.search = counting
    state, goal = point_states(torch.zeros(1, 2)), torch.tensor([[0.9, -0.9]])
    actions = [planner.plan(state, goal) for _ in range(9)]
    assert len(calls) == 3  # searches at steps 0, 4 and 8
    # steps 0-1 take knot 0, steps 2-3 knot 1 (each knot held horizon / knots = 2 steps)
    assert torch.equal(actions[0], actions[1]) and torch.equal(actions[2], actions[3])
    planner.reset()
    planner.plan(state, goal)
    assert len(calls) == 4  # a reset forgets the plan: the next call searches


def test_warm_start_shifts_the_plan_by_the_knots_executed():
    planner = make(horizon=6, knots=3, replan_every=4)
    plan = torch.arange(6, dtype=torch.float32).view(1, 3, 2) / 10
    planner._plan, planner._step = plan.clone(), 4  # two knots of two steps executed
    centre = planner._centre(point_states(torch.zeros(1, 2)), torch.zeros(1, 2))
    assert torch.equal(centre, torch.stack([plan[0, 2], plan[0, 2], plan[0, 2]])[None])
    planner._step = 2
    centre = planner._centre(point_states(torch.zeros(1, 2)), torch.zeros(1, 2))
    assert torch.equal(centre, torch.stack([plan[0, 1], plan[0, 2], plan[0, 2]])[None])


def test_policy_init_starts_from_the_policy_mean_action():
    # GaussianPolicy's mean is gain * (goal - pos) / STEP, clipped
    policy = GaussianPolicy(2, gain=0.5, std=0.1)
    planner = make(policy, init="policy")
    pos, goal = torch.tensor([[0.1, 0.0]]), torch.tensor([[0.3, -0.2]])
    centre = planner._centre(point_states(pos), goal)
    mean = (0.5 * (goal - pos) / STEP).clamp(-1, 1)
    assert torch.allclose(centre, mean[:, None].expand(1, 2, 2))


def test_best_step_scores_the_closest_approach_and_ranks_falls_last():
    # Two one-knot sequences from pos 0 toward a goal at 1.0 (STEP 0.5 a step, 4 steps):
    # a=0.5 reaches the goal at step 4 and stays; a=1.0 passes through it at step 2 and
    # overshoots to 2.0. Their returns favour the first; their best steps tie at 0.
    planner = make(horizon=4, knots=1, replan_every=1, score="best_step")
    state, goal = point_states(torch.zeros(1, 2)), torch.tensor([[1.0, 0.0]])
    seqs = torch.tensor([[[[0.5, 0.0]], [[1.0, 0.0]]]]).repeat_interleave(4, dim=2)
    result = planner.rollout.roll_action_sequences(state, goal, seqs)
    assert result.rewards.shape == (1, 2, 4) and result.final_state.shape == (2, 4)
    assert result.returns[0, 0] > result.returns[0, 1]
    assert torch.allclose(planner.score(result, goal), torch.zeros(1, 2), atol=1e-6)
    # over 6 steps a=0.5 and a=0.4 pass through the goal (steps 4 and 5) and stay in
    # reach; a=(1, 1) ends at (3, 3), beyond FALL (3.0): it ranks below both
    seqs = torch.tensor([[[[0.5, 0.0]], [[0.4, 0.0]], [[1.0, 1.0]]]]).repeat_interleave(6, 2)
    far = make(horizon=6, knots=1, replan_every=1, score="best_step")
    scores = far.score(far.rollout.roll_action_sequences(state, goal, seqs), goal)
    assert torch.allclose(scores[0, :2], torch.zeros(2), atol=1e-6)
    assert scores[0, 2] < -1.0
    with pytest.raises(ValueError, match="unknown score"):
        make(score="median")


class GeometricPointTask(PointTask):
    """The point task reporting its geometry: the distance to the goal stands in for the
    goal angle, the distance from the origin for the stray."""

    def rotation_distance(self, state, goal):
        return (state[:, : self.dim] - goal).norm(dim=1)

    def goal_distance(self, state):
        return state[:, : self.dim].norm(dim=1)


def make_reach(**kw) -> CEMPlanner:
    settings = dict(horizon=6, knots=1, population=8, elites=2, iterations=1, init_std=0.5,
                    min_std=0.01, smoothing=0.2, replan_every=1, init="zero", gamma=1.0,
                    bootstrap="none", device=torch.device("cpu"), seed=0, score="reach")
    settings.update(kw)
    return CEMPlanner(GeometricPointTask(2), GaussianPolicy(2), PointDynamics(2), **settings)


def test_reach_costs_closest_approach_before_a_fall_plus_stray_plus_a_fall():
    # From pos 0, goal (1, 0), 6 steps of 0.5 * a: a=(0.5, 0) reaches the goal at step 4
    # (closest 0, stray 1.5 at step 6); a=(0.4, 0) at step 5 (closest 0, stray 1.2);
    # a=(1, 1) is closest at step 1, (0.5, 0.5), at sqrt(0.5), then leaves FALL (3.0) at
    # step 5 (|(2.5, 2.5)| = 3.54): that approach, stray |(3, 3)|, plus 1.
    planner = make_reach(position_weight=2.0)
    state, goal = point_states(torch.zeros(1, 2)), torch.tensor([[1.0, 0.0]])
    seqs = torch.tensor([[[[0.5, 0.0]], [[0.4, 0.0]], [[1.0, 1.0]]]]).repeat_interleave(6, 2)
    result = planner.rollout.roll_action_sequences(state, goal, seqs, keep_states=True)
    assert len(result.states) == 6 and torch.equal(result.states[-1], result.final_state)
    cost = planner.reach_cost(result, goal)[0]
    expected = torch.tensor([0.0 + 2.0 * 1.5, 0.0 + 2.0 * 1.2,
                             math.sqrt(0.5) + 2.0 * math.hypot(3.0, 3.0) + 1.0])
    assert torch.allclose(cost, expected, atol=1e-5), cost
    assert torch.equal(planner.score(result, goal), -planner.reach_cost(result, goal))
    # no stray cost: the two that reach tie, and a sequence that falls at once costs pi + 1
    free = make_reach(position_weight=0.0)
    start = point_states(torch.tensor([[2.9, 0.0]]))
    seqs = torch.tensor([[[[1.0, 0.0]]]]).repeat_interleave(6, 2)
    fell = free.reach_cost(free.rollout.roll_action_sequences(start, goal, seqs, True), goal)
    assert torch.allclose(fell, torch.tensor([[math.pi + 1.0]]))
    # without keep_states the rollout keeps none (the other scores need none)
    assert planner.rollout.roll_action_sequences(state, goal, seqs).states == ()


def test_reach_search_gets_to_the_goal_and_needs_a_task_with_geometry():
    planner = make_reach(population=128, elites=8, iterations=4, knots=2, horizon=4,
                         replan_every=2, position_weight=0.1)
    pos, goal = torch.zeros(1, 2), torch.tensor([[0.6, -0.4]])
    state = point_states(pos)
    for _ in range(6):
        action = planner.plan(state, goal)
        pos = pos + STEP * action
        state = torch.cat([pos, action], dim=1)
    assert (pos - goal).norm() < 0.15, pos
    with pytest.raises(ValueError, match="GoalGeometry"):
        make(score="reach")
    plugin = CEMPlannerPlugin()
    with pytest.raises(UserError, match="score 'reach' needs a task"):
        plugin.create(CEMOptions(score="reach"), PointTask(2), GaussianPolicy(2),
                      PointDynamics(2), torch.device("cpu"), seed=0)
    built = plugin.create(CEMOptions(score="reach", position_weight=5.0),
                          GeometricPointTask(2), GaussianPolicy(2), PointDynamics(2),
                          torch.device("cpu"), seed=0)
    assert built.scoring == "reach" and built.position_weight == 5.0


def test_last_action_init_holds_the_states_previous_action():
    planner = make(init="last_action")
    state = torch.tensor([[0.1, 0.0, 0.4, -0.7]])  # pos (2), prev_action (2)
    centre = planner._centre(state, torch.zeros(1, 2))
    assert torch.equal(centre, torch.tensor([[[0.4, -0.7], [0.4, -0.7]]]))


def test_deterministic_for_a_seed():
    state, goal = point_states(torch.tensor([[0.1, 0.2]])), torch.tensor([[-0.4, 0.3]])
    a = make(seed=3).plan(state, goal)
    b = make(seed=3).plan(state, goal)
    c = make(seed=4).plan(state, goal)
    assert torch.equal(a, b) and not torch.equal(a, c)


def test_options_validate_in_one_line_and_the_plugin_builds():
    with pytest.raises(ValidationError, match=r"knots \(4\) must divide horizon \(30\)"):
        CEMOptions(knots=4)
    with pytest.raises(ValidationError, match=r"elites \(9\) must be at most population \(8\)"):
        CEMOptions(population=8, elites=9)
    with pytest.raises(ValidationError, match=r"replan_every \(31\) must be at most horizon"):
        CEMOptions(replan_every=31)
    plugin = CEMPlannerPlugin()
    task = PointTask(2)
    planner = plugin.create(CEMOptions(horizon=4, knots=2, population=8, elites=2,
                                       replan_every=2), task, GaussianPolicy(2),
                            PointDynamics(2), torch.device("cpu"), seed=0)
    assert planner.plan(point_states(torch.zeros(2, 2)), torch.zeros(2, 2)).shape == (2, 2)
    with pytest.raises(UserError, match="planner.options"):
        plugin.create({"knots": 7}, task, GaussianPolicy(2), PointDynamics(2),
                      torch.device("cpu"), seed=0)
    with pytest.raises(UserError, match="dynamics model predicts states of 6"):
        plugin.create(CEMOptions(), task, GaussianPolicy(2), PointDynamics(3),
                      torch.device("cpu"), seed=0)


def test_plan_eval_runs_the_cem_planner_end_to_end(tmp_path, fake_plugins):
    import json

    from typer.testing import CliRunner

    from lookahead_cli.cli import app
    from tests.fakes.point import write_dynamics_run, write_policy_run

    prun = write_policy_run(tmp_path / "policy", gain=0.0, std=0.6,
                            sim_options={"object": "cube", "max_episode_steps": 12})
    drun = write_dynamics_run(tmp_path / "dyn")
    out = tmp_path / "eval"
    result = CliRunner().invoke(app, [
        "plan-eval", "--policy-run", str(prun), "--dynamics-run", str(drun),
        "--episodes", "3", "--num-envs", "3", "--set", "planner.name=cem",
        "--set", "planner.options.horizon=4", "--set", "planner.options.knots=2",
        "--set", "planner.options.population=64", "--set", "planner.options.replan_every=2",
        "--set", "planner.options.init=zero", "--set", "planner.options.score=return",
        "--set", "timing_steps=2",
        "--run-dir", str(out), "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout.strip().splitlines()[-1])
    rows = {r["method"]: r for r in report["rows"]}
    # a policy that does not move (gain 0) against a search in the exact model
    assert rows["ppo-mpc"]["average_reward"]["mean"] > rows["ppo"]["average_reward"]["mean"]
    assert rows["ppo-mpc"]["consecutive_successes"] > rows["ppo"]["consecutive_successes"]
    assert "name: cem" in (out / "config.yaml").read_text()
    markdown = (out / "report.md").read_text()
    assert "planner cem (horizon=4, knots=2, population=64" in markdown
