"""How well a learned dynamics model ranks the planner's candidates, against the simulator.

PPO-MPC acts on the order a model puts its N imagined trajectories in: the mean first
action of the E best. This script draws the planner's candidates once, through the
simulator itself (the ``oracle`` model: the policy's samples on true imagined states),
scores the *same* action sequences in every learned model given, and compares each
model's scores with the simulator's, state by state. It takes about a minute where a
64-episode ``plan-eval`` takes twenty, so model variants can be compared quickly:

* ``spearman``: the rank correlation of the model's returns with the simulator's over a
  state's N candidates, averaged over states (1: the same order; 0: unrelated);
* ``top_overlap``: the share of the simulator's E best candidates among the model's E
  best (E / N when the order is random);
* ``captured``: how much of the simulator's choice the model's choice is worth,
  ``sum(G*(model's E best) - mean G*) / sum(G*(simulator's E best) - mean G*)``, with
  ``G*`` the simulator's returns and the means over a state's N candidates: 1 picks what
  the simulator picks, 0 is no better than a random pick, below 0 picks worse;
* ``return_error``: the mean |G - G*| of a candidate, in the task's reward units;
* ``over_mean_action``: the mean of ``G*(model's E best) - G*(mean action)``, what the
  model's pick is worth against the trajectory of the policy's mean action (candidate 0,
  always drawn): the deterministic policy, plain PPO's choice. Below 0, the planner's
  pick is worse than not planning, however well it orders the samples among themselves;
  ``over_mean_action_median`` is its median over states (a few states where a candidate
  reaches the goal and earns the bonus can carry the mean) and
  ``better_than_mean_action`` the share of states where the pick beats the mean action.

Those score one shared candidate set. ``executed`` then runs each planner as
``plan-eval`` does (the simulator's and every model's: its own N samples, the step after
the first drawn on its own imagined state, the mean first action of its E best) and
scores the action it would execute through the simulator, followed by the policy's mean
action: ``executed[name]`` is the mean (and median) over states of
``G*(executed action) - G*(mean action)`` and the share of states where it is above 0.
This is the figure closest to what the planner does in the loop. ``--follow K`` scores
that comparison over K simulator steps (the executed action, then K - 1 of the policy's
mean action) before the value, to see whether the gain the value promises at the
horizon is still there further on.

The simulator's own spread (``oracle_gain``: the mean of ``G*(its E best) - mean G*``;
``oracle_over_mean_action``: its pick against the mean action) says how much there is to
pick from. States and goals come from a transition dataset
(``collect``'s), taken at random rows; the planner's options are the paper's (H=2, E=2)
with N as given.

    python examples/benchmarks/model_ranking.py --policy-run RUN[/checkpoints/NAME] \\
        --oracle-run ORACLE --dynamics-run MODEL [--dynamics-run MODEL2 ...] \\
        --dataset DATA.h5 [--states 256] [--trajectories 64]

It prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import h5py
import numpy as np
import torch

from lookahead_cli import layouts
from lookahead_cli.artifacts import load_dynamics_run, load_policy_run
from lookahead_cli.config import load_choice
from lookahead_cli.contracts import Discounted
from lookahead_cli.errors import UserError
from lookahead_cli.planning.lookahead import LookaheadPlanner
from lookahead_cli.planning.plugin import PPO_GAMMA, check_compatible
from lookahead_cli.planning.rollout import ImaginedRollout, PolicySampling


class _ThenMean:
    """Given first actions ``[B, A]`` at step 0, then the policy's mean action."""

    uses_policy = True

    def __init__(self, first: torch.Tensor) -> None:
        self.first = first

    def actions(self, step: int, dist: torch.distributions.Distribution | None,
                batch: int, copies: int) -> torch.Tensor:
        if step == 0:
            return self.first.repeat_interleave(copies, dim=0).clamp(-1.0, 1.0)
        return dist.mean.float().clamp(-1.0, 1.0)


def _spearman(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Rank correlation of the rows of ``a`` and ``b`` ``[B, N]`` (ties broken by order)."""
    ra = a.argsort(dim=1).argsort(dim=1).double()
    rb = b.argsort(dim=1).argsort(dim=1).double()
    ra, rb = ra - ra.mean(dim=1, keepdim=True), rb - rb.mean(dim=1, keepdim=True)
    return (ra * rb).sum(dim=1) / (ra.norm(dim=1) * rb.norm(dim=1)).clamp(min=1e-12)


def compare(model: torch.Tensor, oracle: torch.Tensor, elites: int) -> dict[str, float]:
    """The ranking figures of a model's returns against the simulator's, both ``[B, N]``
    (candidate 0 is the policy's mean action)."""
    top_m = model.topk(elites, dim=1).indices
    top_o = oracle.topk(elites, dim=1).indices
    mean_o = oracle.mean(dim=1)
    picked = oracle.gather(1, top_m).mean(dim=1) - mean_o
    best = oracle.gather(1, top_o).mean(dim=1) - mean_o
    over = picked + mean_o - oracle[:, 0]
    overlap = (top_m.unsqueeze(2) == top_o.unsqueeze(1)).any(dim=2).double().mean()
    return {"spearman": float(_spearman(model, oracle).mean()),
            "top_overlap": float(overlap),
            "captured": float(picked.sum() / best.sum().clamp(min=1e-12)),
            "return_error": float((model - oracle).abs().mean()),
            "over_mean_action": float(over.mean()),
            "over_mean_action_median": float(over.median()),
            "better_than_mean_action": float((over > 0).double().mean())}


def _states(path: Path, count: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    try:
        with h5py.File(path, "r") as data:
            rows = data["state"].shape[0]
            pick = np.sort(np.random.default_rng(seed).choice(rows, min(count, rows),
                                                              replace=False))
            return (torch.from_numpy(data["state"][pick]).float(),
                    torch.from_numpy(data["goal"][pick]).float())
    except (OSError, KeyError) as exc:
        raise UserError(f"--dataset {path}: not a transition dataset ({exc})") from exc


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy-run", type=Path, required=True,
                        help="the guiding policy (a train-policy run or checkpoint)")
    parser.add_argument("--oracle-run", type=Path, required=True,
                        help="a fit-dynamics run of the oracle plugin (the simulator)")
    parser.add_argument("--dynamics-run", type=Path, action="append", required=True,
                        help="a learned model's fit-dynamics run (repeatable)")
    parser.add_argument("--dataset", type=Path, required=True,
                        help="transitions whose states and goals are planned from")
    parser.add_argument("--states", type=int, default=256, help="states planned from")
    parser.add_argument("--trajectories", type=int, default=64, help="N per state")
    parser.add_argument("--horizon", type=int, default=2, help="H (paper: 2)")
    parser.add_argument("--elites", type=int, default=2, help="E (paper: 2)")
    parser.add_argument("--batch", type=int, default=32, help="states per planning call")
    parser.add_argument("--follow", type=int, default=None, metavar="K",
                        help="simulator steps the executed action is scored over (the "
                        "action, then the policy's mean; default: H)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if args.follow is not None and args.follow < 1:
        parser.error("--follow must be at least 1")
    if not 1 <= args.elites <= args.trajectories or args.states < 1 or args.batch < 1:
        parser.error("need 1 <= --elites <= --trajectories, --states >= 1, --batch >= 1")
    torch.set_num_threads(1)
    try:
        print(json.dumps(_measure(args)))
    except UserError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


def _measure(args: argparse.Namespace) -> dict:
    device = torch.device("cpu")
    run = load_policy_run(args.policy_run, device)
    _entry, sim, sim_options = load_choice(run.sim, "simulator")
    task = sim.make_task(sim_options)
    policy = run.policy
    gamma = float(policy.gamma) if isinstance(policy, Discounted) else PPO_GAMMA
    oracle = load_dynamics_run(args.oracle_run, device, "--oracle-run")
    models = {str(p): load_dynamics_run(p, device) for p in args.dynamics_run}
    if oracle.choice.name != "oracle":
        raise UserError(f"--oracle-run {args.oracle_run}: a '{oracle.choice.name}' model, not "
                        "an oracle run (fit-dynamics --dynamics oracle)")
    for loaded in [oracle, *models.values()]:  # the checks plan-eval makes
        layouts.require_runs_match(task, run.sim.name, policy_run=run, dynamics_run=loaded)
        check_compatible(task, policy, loaded.model)

    def rollout(model: object, horizon: int = args.horizon) -> ImaginedRollout:
        return ImaginedRollout(task, policy, model, horizon=horizon, gamma=gamma,
                               bootstrap="after_horizon", autocast="none", device=device)

    truth = rollout(oracle.model)
    follow = rollout(oracle.model, args.follow or args.horizon)
    scorers = {name: rollout(m.model) for name, m in models.items()}
    state, goal = _states(args.dataset, args.states, args.seed)
    generator = torch.Generator().manual_seed(args.seed)
    sampling = PolicySampling(generator, mean_candidate=True)
    n, h = args.trajectories, args.horizon
    planners = {name: LookaheadPlanner(task, policy, m.model, horizon=h, trajectories=n,
                                       elites=args.elites, gamma=gamma,
                                       bootstrap="after_horizon", autocast="none",
                                       device=device, seed=args.seed)
                for name, m in [("oracle", oracle), *models.items()]}
    returns_o: list[torch.Tensor] = []
    returns_m: dict[str, list[torch.Tensor]] = {name: [] for name in models}
    executed: dict[str, list[torch.Tensor]] = {name: [] for name in planners}
    for start in range(0, state.shape[0], args.batch):
        s, g = state[start:start + args.batch], goal[start:start + args.batch]
        result = truth.evaluate(s, g, n, sampling)
        sequences = torch.stack(result.steps, dim=1).view(s.shape[0], n, h, -1)
        returns_o.append(result.returns)
        for name, scorer in scorers.items():
            returns_m[name].append(scorer.evaluate_action_sequences(s, g, sequences))
        mean_action = follow.evaluate(s, g, 1, _ThenMean(result.steps[0].view(
            s.shape[0], n, -1)[:, 0])).returns[:, 0]
        for name, planner in planners.items():
            chosen = planner.plan(s, g)
            executed[name].append(follow.evaluate(s, g, 1, _ThenMean(chosen)).returns[:, 0]
                                  - mean_action)
    oracle_returns = torch.cat(returns_o).double()
    top = oracle_returns.topk(args.elites, dim=1).values.mean(dim=1)
    return {
        "policy_run": str(args.policy_run), "dataset": str(args.dataset),
        "states": int(state.shape[0]), "trajectories": n, "horizon": h,
        "elites": args.elites, "follow": args.follow or args.horizon,
        "oracle_gain": float((top - oracle_returns.mean(dim=1)).mean()),
        "oracle_spread": float(oracle_returns.std(dim=1).mean()),
        "oracle_over_mean_action": float((top - oracle_returns[:, 0]).mean()),
        "oracle_over_mean_action_median": float((top - oracle_returns[:, 0]).median()),
        "models": {name: compare(torch.cat(r).double(), oracle_returns, args.elites)
                   for name, r in returns_m.items()},
        "executed": {name: _summary(torch.cat(r).double()) for name, r in executed.items()},
    }


def _summary(gain: torch.Tensor) -> dict[str, float]:
    return {"over_mean_action": float(gain.mean()),
            "over_mean_action_median": float(gain.median()),
            "better_than_mean_action": float((gain > 0).double().mean())}


if __name__ == "__main__":
    raise SystemExit(main())
