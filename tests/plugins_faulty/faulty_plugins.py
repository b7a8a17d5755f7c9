"""Test-only plugins with planted faults, installed by the tests as the distribution
``lookahead-faulty`` (entry points, as a third party ships them; see ``conftest.py``).

``honest`` is a correct 2-D reaching simulator; each other simulator is ``honest`` with
one fault a new plugin author could make:

* ``dishonest``: its reward is ``2 r + 1`` instead of ``task.reward``;
* ``nondeterministic``: ``reset`` draws from an unseeded generator;
* ``wrong-final``: ``info["final_state"]`` is the state after the reset;
* ``renamed``: a correct simulator whose layout has the sizes of ``honest``'s under other
  names (another system that happens to be as long);
* ``raising``: ``step`` raises after a few steps;
* ``badquat``: declares ``object_quat`` with 3 values.

``steady`` is a policy (no training: a proportional controller towards the goal) and
``exact`` a dynamics model (the honest system's own equations), so that the whole
pipeline runs in seconds; ``wild`` is a policy whose actions leave ``[-1, 1]`` and whose
deterministic action is not repeatable; ``crashing`` a policy whose ``train`` raises;
``exploding`` a planner whose ``plan`` raises.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch
from pydantic import Field

from lookahead_cli.config import Options
from lookahead_cli.contracts import (
    DynamicsModel,
    DynamicsPlugin,
    Planner,
    PlannerPlugin,
    Policy,
    PolicyPlugin,
    SimulatorPlugin,
    StateLayout,
    StepResult,
    Task,
    VectorEnv,
)

LAYOUT = StateLayout((("pos", 2), ("vel", 2), ("prev_action", 2)))
RENAMED = StateLayout((("angle", 2), ("rate", 2), ("last_command", 2)))
BAD_QUAT = StateLayout((("pos", 2), ("object_quat", 3), ("spin", 1)))
DT, GAIN, DAMPING = 0.1, 2.0, 1.0


class ReachOptions(Options):
    max_episode_steps: int = Field(30, gt=0, description="Time limit in control steps.")
    arena: float = Field(1.0, gt=0, description="The episode ends beyond |x| or |y| > arena.")
    fail_after: int = Field(5, ge=0, description="raising: steps before step() raises.")
    success_radius: float = Field(0.3, gt=0, description="Goal reached within this (m).")


class ReachTask(Task):
    """Reach the goal position; fall off the arena."""

    action_size = 2
    goal_size = 2

    def __init__(self, options: ReachOptions, layout: StateLayout = LAYOUT) -> None:
        self.options = options
        self.layout = layout
        self.obs_size = layout.size + 2

    def observe(self, state, goal):
        return torch.cat([state, goal], dim=-1)

    def reward(self, state, action, next_state, goal):
        dist = torch.linalg.vector_norm(next_state[:, :2] - goal, dim=-1)
        return -dist - 0.01 * action.pow(2).sum(-1) + self.success(next_state, goal).float()

    def success(self, state, goal):
        return torch.linalg.vector_norm(state[:, :2] - goal, dim=-1) < self.options.success_radius

    def fallen(self, state):
        return state[:, :2].abs().amax(-1) > self.options.arena


def next_states(state: np.ndarray, action: np.ndarray) -> np.ndarray:
    """The honest system: a damped point mass; the last 2 values hold the action."""
    nxt = state.copy()
    vel = state[:, 2:4] + DT * (GAIN * action - DAMPING * state[:, 2:4])
    nxt[:, 0:2] = state[:, 0:2] + DT * vel
    nxt[:, 2:4] = vel
    nxt[:, 4:6] = action
    return nxt.astype(np.float32)


class ReachEnv(VectorEnv):
    layout_of_task = LAYOUT

    def __init__(self, options: ReachOptions, num_envs: int, seed: int) -> None:
        self.options = options
        self.num_envs = num_envs
        self.task = ReachTask(options, self.layout_of_task)
        self.max_episode_steps = options.max_episode_steps
        self.control_dt = DT
        self.rng = np.random.default_rng(seed)
        self.state = np.zeros((num_envs, 6), np.float32)
        self.goal = np.zeros((num_envs, 2), np.float32)
        self.ret = np.zeros(num_envs)
        self.len = np.zeros(num_envs, np.int64)
        self.succ = np.zeros(num_envs)
        self.steps = 0

    def reset_rows(self, rows: np.ndarray) -> None:
        k = int(rows.sum())
        self.state[rows] = 0.0
        self.state[rows, :2] = self.rng.uniform(-0.5, 0.5, (k, 2))
        self.goal[rows] = self.rng.uniform(-0.5, 0.5, (k, 2))
        self.ret[rows], self.len[rows], self.succ[rows] = 0.0, 0, 0.0

    def reset(self, seed=None):
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self.reset_rows(np.ones(self.num_envs, bool))
        return self.state.copy(), self.goal.copy()

    def reward_of(self, state, action, nxt, goal) -> np.ndarray:
        t = torch.from_numpy
        return self.task.reward(t(state), t(action), t(nxt), t(goal)).numpy().astype(np.float32)

    def step(self, action):
        self.steps += 1
        a = np.clip(np.asarray(action, np.float32), -1, 1)
        prev, goal = self.state.copy(), self.goal.copy()
        nxt = next_states(prev, a)
        reward = self.reward_of(prev, a, nxt, goal)
        t = torch.from_numpy
        success = self.task.success(t(nxt), t(goal)).numpy()
        terminated = self.task.fallen(t(nxt)).numpy()
        self.len += 1
        self.ret += reward
        self.succ += success
        truncated = (self.len >= self.max_episode_steps) & ~terminated
        done = terminated | truncated
        nan = np.full(self.num_envs, np.nan, np.float32)
        info = {"final_state": nxt.copy(), "success": success,
                "episode_return": np.where(done, self.ret, nan).astype(np.float32),
                "episode_length": np.where(done, self.len, nan).astype(np.float32),
                "episode_successes": np.where(done, self.succ, nan).astype(np.float32)}
        self.state = nxt
        new_goal = success & ~done
        self.goal[new_goal] = self.rng.uniform(-0.5, 0.5, (int(new_goal.sum()), 2))
        if done.any():
            self.reset_rows(done)
        return StepResult(self.state.copy(), self.goal.copy(), reward, terminated, truncated,
                          info)


class DishonestEnv(ReachEnv):
    def reward_of(self, state, action, nxt, goal):
        return 2.0 * super().reward_of(state, action, nxt, goal) + 1.0


class NondeterministicEnv(ReachEnv):
    def reset(self, seed=None):
        self.rng = np.random.default_rng()  # the seed is ignored
        self.reset_rows(np.ones(self.num_envs, bool))
        return self.state.copy(), self.goal.copy()


class WrongFinalEnv(ReachEnv):
    def step(self, action):
        res = super().step(action)
        res.info["final_state"] = res.state.copy()  # the state after the reset
        return res


class RenamedEnv(ReachEnv):
    layout_of_task = RENAMED


class RaisingEnv(ReachEnv):
    def step(self, action):
        if self.steps >= self.options.fail_after:
            raise RuntimeError("actuator 3 exploded")
        return super().step(action)


class BadQuatEnv(ReachEnv):
    layout_of_task = BAD_QUAT


class _Sim(SimulatorPlugin):
    Options = ReachOptions
    summary = "Test-only reaching simulator."
    env_class: type[ReachEnv] = ReachEnv

    def make_task(self, options):
        return ReachTask(options, self.env_class.layout_of_task)

    def make_env(self, options, num_envs, seed):
        return self.env_class(options, num_envs, seed)


class HonestSim(_Sim):
    env_class = ReachEnv
    #: ``--arena`` on the commands that take a simulator.
    shortcuts = ("arena",)


class DishonestSim(_Sim):
    env_class = DishonestEnv


class NondeterministicSim(_Sim):
    env_class = NondeterministicEnv


class WrongFinalSim(_Sim):
    env_class = WrongFinalEnv


class RenamedSim(_Sim):
    env_class = RenamedEnv


class RaisingSim(_Sim):
    env_class = RaisingEnv


class BadShortcutSim(_Sim):
    """Declares a shortcut flag for a field its options lack."""

    shortcuts = ("arena", "walls")


class BadQuatSim(_Sim):
    env_class = BadQuatEnv


# ------------------------------------------------------------------ policy and model


class SteadyPolicy(Policy):
    """Acts towards the goal: ``clip(3 (goal - pos))``; value 0."""

    def __init__(self, obs_size: int, action_size: int) -> None:
        self.obs_size, self.action_size = obs_size, action_size

    def mean(self, obs):
        return (3.0 * (obs[:, -2:] - obs[:, :2])).clamp(-1, 1)

    def act(self, obs, deterministic=False):
        return self.mean(obs)

    def distribution_and_value(self, obs):
        return (torch.distributions.Normal(self.mean(obs), 0.2),
                torch.zeros(obs.shape[0]))

    def save(self, directory):
        Path(directory).mkdir(parents=True, exist_ok=True)
        (Path(directory) / "meta.json").write_text(
            json.dumps({"obs_size": self.obs_size, "action_size": self.action_size}))


class SteadyPolicyPlugin(PolicyPlugin):
    class Options(Options):
        pass

    summary = "Test-only proportional controller (trains instantly)."

    def train(self, env, options, ctx):
        """Steps ``env`` for the step budget with its own actions (nothing to learn)."""
        policy = SteadyPolicy(env.task.obs_size, env.task.action_size)
        state, goal = env.reset(seed=ctx.seed)
        for step in range(0, ctx.total_steps, env.num_envs):
            obs = env.task.observe(torch.from_numpy(state), torch.from_numpy(goal))
            res = env.step(policy.act(obs).numpy())
            state, goal = res.state, res.goal
            ctx.log(step + env.num_envs, {"reward": float(res.reward.mean())})
        return policy

    def load(self, directory, device):
        meta = json.loads((Path(directory) / "meta.json").read_text())
        return SteadyPolicy(meta["obs_size"], meta["action_size"])


class ExactModel(DynamicsModel):
    def __init__(self, layout: StateLayout, action_size: int) -> None:
        self.layout, self.action_size = layout, action_size

    def predict(self, state, action):
        return torch.from_numpy(next_states(state.numpy(), action.clamp(-1, 1).numpy()))

    def save(self, directory):
        Path(directory).mkdir(parents=True, exist_ok=True)
        (Path(directory) / "meta.json").write_text(json.dumps(
            {"layout": self.layout.to_dict(), "action_size": self.action_size}))


class ExactPlugin(DynamicsPlugin):
    class Options(Options):
        pass

    summary = "Test-only exact model of the honest system (fits instantly)."

    def create(self, layout, action_size, options, device):
        return ExactModel(layout, action_size)

    def fit(self, model, data, options, ctx):
        return {"fitted": "nothing to fit"}

    def load(self, directory, device):
        meta = json.loads((Path(directory) / "meta.json").read_text())
        return ExactModel(StateLayout.from_dict(meta["layout"]), meta["action_size"])


class WildPolicy(SteadyPolicy):
    """Acts outside [-1, 1], and its deterministic action is not repeatable."""

    def act(self, obs, deterministic=False):
        return 3.0 * torch.randn(obs.shape[0], self.action_size)


class WildPolicyPlugin(SteadyPolicyPlugin):
    def train(self, env, options, ctx):
        return WildPolicy(env.task.obs_size, env.task.action_size)

    def load(self, directory, device):
        meta = json.loads((Path(directory) / "meta.json").read_text())
        return WildPolicy(meta["obs_size"], meta["action_size"])


class ExplodingPlannerPlugin(PlannerPlugin):
    """A planner whose plan raises (a bug in a third party's planner)."""

    class Options(Options):
        pass

    summary = "Test-only planner that raises."

    def create(self, options, task, policy, dynamics, device, seed):
        class Exploding(Planner):
            def plan(self, state, goal):
                raise ValueError("singular matrix")

        return Exploding()


class CrashingPolicyPlugin(SteadyPolicyPlugin):
    """A policy plugin whose training code has a bug."""

    def train(self, env, options, ctx):
        return 1 / 0
