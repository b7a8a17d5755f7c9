"""What the core's plugin boundary costs per call (docs/plugins.md).

The core reaches every plugin object through a checking wrapper
(:mod:`lookahead_cli.checks`): shapes are checked and an exception inside the plugin
becomes one :class:`~lookahead_cli.errors.PluginError` line. This script times, in one
process and one run, a simulator's ``step``, a policy's ``act`` and a dynamics model's
``predict`` called directly and through their wrappers, alternating the two in rounds so
that a change of machine load hits both, and prints the per-call times and their ratio.

The default is the template's point mass (numpy, a few microseconds a step: the worst
case for a fixed overhead); ``--sim pybullet`` times the hand. Run from the repository
root::

    python examples/benchmarks/boundary_overhead.py [--sim pointmass] [--calls 2000]

It prints one JSON object; compare the rows of one run with each other.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable

import numpy as np
import torch

from lookahead_cli import checks, registry
from lookahead_cli.data.model_errors import NoChange


class _ZeroPolicy:
    """A policy without work (its cost is the call itself)."""

    def __init__(self, obs_size: int, action_size: int) -> None:
        self.obs_size, self.action_size = obs_size, action_size

    def act(self, obs: torch.Tensor, deterministic: bool = False) -> torch.Tensor:
        return torch.zeros(obs.shape[0], self.action_size)

    def distribution_and_value(self, obs: torch.Tensor):
        mean = torch.zeros(obs.shape[0], self.action_size)
        return torch.distributions.Normal(mean, 1.0), torch.zeros(obs.shape[0])

    def save(self, directory) -> None:
        pass


def _per_call_us(fn: Callable[[], object], calls: int) -> float:
    start = time.perf_counter()
    for _ in range(calls):
        fn()
    return (time.perf_counter() - start) / calls * 1e6


def _pair(direct: Callable[[], object], wrapped: Callable[[], object], calls: int,
          rounds: int) -> dict[str, float]:
    """Median per-call microseconds of both, measured in alternating rounds."""
    a, b = [], []
    for _ in range(rounds):
        a.append(_per_call_us(direct, calls))
        b.append(_per_call_us(wrapped, calls))
    d, w = float(np.median(a)), float(np.median(b))
    return {"direct_us": d, "wrapped_us": w, "overhead_us": w - d, "ratio": w / d}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sim", default="pointmass", help="simulator plugin")
    parser.add_argument("--num-envs", type=int, default=4)
    parser.add_argument("--calls", type=int, default=2000, help="calls per round")
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    torch.set_num_threads(1)

    factory = registry.load("simulator", args.sim)
    options = factory.Options()
    env = factory.make_env(options, args.num_envs, 0)
    wrapped_env = checks.checked_env(env, checks.label_of(factory))
    task = env.task
    env.reset(seed=0)
    action = np.zeros((args.num_envs, task.action_size), np.float32)
    rows = {"step": _pair(lambda: env.step(action), lambda: wrapped_env.step(action),
                          args.calls, args.rounds)}
    env.close()

    policy = _ZeroPolicy(task.obs_size, task.action_size)
    wrapped_policy = checks.checked_policy(policy, "policy")
    obs = torch.zeros(args.num_envs, task.obs_size)
    rows["act"] = _pair(lambda: policy.act(obs), lambda: wrapped_policy.act(obs),
                        args.calls, args.rounds)
    model = NoChange(task.layout, task.action_size)
    wrapped_model = checks.checked_dynamics(model, "model")
    state = torch.zeros(args.num_envs, task.layout.size)
    act = torch.zeros(args.num_envs, task.action_size)
    rows["predict"] = _pair(lambda: model.predict(state, act),
                            lambda: wrapped_model.predict(state, act), args.calls,
                            args.rounds)
    print(json.dumps({"sim": args.sim, "num_envs": args.num_envs, "calls": args.calls,
                      "rounds": args.rounds, "rows": rows}))


if __name__ == "__main__":
    main()
