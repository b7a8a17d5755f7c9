"""Building a planner from a policy, a fit-dynamics run and a planner choice.

The one way every stage that plans gets its planner: ``plan-eval``, ``generalize`` and
``benchmark cost`` (through :func:`lookahead_cli.sweeps.evaluate.evaluate_methods`) and
``collect`` with a planner (the simulator-backed teacher). It checks that the model run
was made for the task's layout and sizes, loads the planner plugin and wraps the planner
so that its faults name it.
"""

from __future__ import annotations

from typing import Any

import torch

from .. import checks, layouts
from ..config import PlannerChoice, load_choice
from ..contracts import Planner, Policy, Task
from .plugin import check_compatible


def build_planner(choice: PlannerChoice, task: Task, simulator: str, policy: Policy,
                  dynamics_run: Any, device: torch.device, seed: int) -> Planner:
    """The planner ``choice`` names, guided by ``policy`` in ``dynamics_run``'s model.

    Args:
        choice: the planner plugin and its options (defaults are filled in place).
        task: the simulator's task.
        simulator: the simulator plugin's name (for the layout check).
        policy: the guiding policy.
        dynamics_run: a loaded fit-dynamics run (:func:`lookahead_cli.artifacts.load_dynamics_run`).
        device: where the planner computes.
        seed: the planner's seed.

    Raises:
        UserError: a model run of another layout or size, or planner options that fail.
        PluginError: the planner plugin failing to build.
    """
    layouts.require_runs_match(task, simulator, dynamics_run=dynamics_run)
    check_compatible(task, policy, dynamics_run.model)
    _entry, factory, options = load_choice(choice, "planner")
    label = checks.label_of(factory)
    planner = checks.call(label, "create()", factory.create, options, task, policy,
                          dynamics_run.model, device, int(seed))
    return checks.checked_planner(planner, label)
