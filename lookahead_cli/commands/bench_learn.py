"""``lookahead benchmark learn``: goals per episode against samples, for training runs."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from ..stages.learn import LearnBenchConfig, learn_benchmark
from .common import (
    Session,
    command,
)
from .options import field_option

EpisodesOpt = field_option(LearnBenchConfig, "episodes", "--episodes")
NumEnvsOpt = field_option(LearnBenchConfig, "num_envs", "--num-envs")
EveryOpt = field_option(LearnBenchConfig, "every", "--every")
BudgetOpt = field_option(LearnBenchConfig, "budget", "--budget")


@command("benchmark-learn")
def learn(
    session: Session,
    runs: Annotated[Optional[list[Path]], typer.Argument(
        help="train-policy run directories (their checkpoints/step_* are evaluated).",
        show_default=False)] = None,
    episodes: EpisodesOpt = None,
    num_envs: NumEnvsOpt = None,
    every: EveryOpt = None,
    budget: BudgetOpt = None,
) -> None:
    """Goals per episode against training samples, one row per checkpoint and run.

    Each numbered checkpoint is played deterministically on the same starts: on the run's
    task and goals, and for a curriculum run also on its curriculum's goals at that
    checkpoint. Results are cached per checkpoint inside each run (a rerun evaluates only
    new checkpoints). Writes report.md, report.json, learn.csv and learn.png. Example:
    lookahead benchmark learn runs/cube-a runs/cube-b --every 5 --budget 5000000
    """
    layers = session.layers({
        "runs": [str(p) for p in runs] if runs else None, "episodes": episodes,
        "num_envs": num_envs, "every": every, "budget": budget})
    session.show(learn_benchmark(layers, session.run_dir))
