"""How often a controller finishes what the teacher started: episodes that start from a
teacher's states a few steps before it reached its goal (``train-policy``'s
``demo_starts``), with that goal.

For each window ``W`` in ``--windows``, ``--episodes`` episodes start from states of the
teacher file at most ``W`` control steps before one of its successes (every episode; the
simulator and its options are the file's) and last the teacher's remaining steps plus
``--slack``. Two controllers are played on the same starts: *hold* repeats the previous
action (absolute targets: the teacher's last target, held; relative ones: its last step
again, the targets moving on at the same rate), and,
with ``--policy-run``, that run's deterministic policy. Prints goals per episode (at
these lengths about the share of first goals reached) and falls per controller, and one
JSON object.

    python examples/benchmarks/teacher_finish.py \\
        --demos examples/teachers/cube-cem-mujoco/transitions.h5 [--policy-run RUN] \\
        [--windows 5,10,20,40] [--episodes 64]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from lookahead_cli import checks, registry
from lookahead_cli.artifacts import read_run_config
from lookahead_cli.config import PolicyChoice, SimulatorChoice, load_choice
from lookahead_cli.data.reader import open_dataset
from lookahead_cli.evaluation import Controller, PolicyController, evaluate, summarize
from lookahead_cli.task.demo_starts import DemoStartOptions, read_teacher_starts


class Hold(Controller):
    """Repeats the previous action (the state's ``prev_action``)."""

    name = "hold"

    def __init__(self, prev: slice) -> None:
        self.prev = prev

    def act(self, state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        return state[:, self.prev].clone()


def finish_rates(demos: Path, windows: list[int], episodes: int, slack: int,
                 num_envs: int, policy_run: Path | None, seed: int) -> list[dict]:
    """One row per window: goals per episode and falls of each controller."""
    with open_dataset(demos, "--demos") as ds:
        attrs = ds.attrs
    starts = read_teacher_starts(demos, max(windows), "--demos")
    sim = SimulatorChoice(name=attrs["simulator"], options=attrs["sim_options"])
    _entry, factory, options = load_choice(sim, "sim")
    task = factory.make_task(options)
    controllers: list[Controller] = [Hold(task.layout.slice("prev_action"))]
    if policy_run is not None:
        choice = PolicyChoice.model_validate(read_run_config(policy_run)["policy"])
        weights = policy_run / "policy"  # a finished run; a running one: its last checkpoint
        if not weights.is_dir():
            weights = policy_run / "checkpoints" / "last"
        policy = registry.load("policy", choice.name).load(weights, torch.device("cpu"))
        controllers.append(PolicyController(task, policy, True, policy_run.name))
    rows = []
    for w in windows:
        row: dict = {"window": w, "starts": int((starts.steps_to_goal <= w).sum())}
        schedule = DemoStartOptions(share=1.0, lookback=max(windows), start_lookback=w,
                                    window=1 << 40, episode_steps=slack)
        for ctrl in controllers:
            with checks.make_env(factory, options, num_envs, seed) as env:
                env.set_start_states(starts, schedule)
                stats = evaluate(env, ctrl, episodes, seed, torch.device("cpu"))
                limit = int(env.max_episode_steps)
            s = summarize(stats, method=ctrl.name, max_episode_steps=limit)
            row[ctrl.name] = {"goals_per_episode": s["consecutive_successes"],
                              "fall_rate": s["fall_rate"]}
        rows.append(row)
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--demos", type=Path, required=True, help="the teacher's file")
    parser.add_argument("--policy-run", type=Path, default=None,
                        help="a train-policy run of the file's layout to play as well "
                        "(its policy/, else its last checkpoint)")
    parser.add_argument("--windows", default="5,10,20,40",
                        help="steps before the teacher's success, comma-separated")
    parser.add_argument("--episodes", type=int, default=64)
    parser.add_argument("--slack", type=int, default=60,
                        help="steps an episode lasts beyond the teacher's success")
    parser.add_argument("--num-envs", type=int, default=16)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    windows = [int(w) for w in args.windows.split(",")]
    rows = finish_rates(args.demos, windows, args.episodes, args.slack, args.num_envs,
                        args.policy_run, args.seed)
    names = [k for k in rows[0] if isinstance(rows[0][k], dict)]
    print("window  starts  " + "  ".join(f"{n:>22}" for n in names))
    for r in rows:
        cells = "  ".join(f"{r[n]['goals_per_episode']:>10.2f} goals {r[n]['fall_rate']:>4.2f} fall"
                          for n in names)
        print(f"{r['window']:>6}  {r['starts']:>6}  {cells}")
    print(json.dumps({"rows": rows, "demos": str(args.demos), "episodes": args.episodes,
                      "slack": args.slack}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
