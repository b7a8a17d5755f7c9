"""Each check's config (typed, with its plugin choices) resolved from a command's
:class:`~lookahead_cli.stages.base.Layers`, and the check run on what it selects."""

from __future__ import annotations

from typing import Any

from pydantic import Field

from ..config import (
    CommandConfig,
    DynamicsChoice,
    PlannerChoice,
    PolicyChoice,
    Resolved,
    SimulatorChoice,
)
from ..contracts import VectorEnv
from ..errors import UserError
from ..layouts import FullLayout
from ..stages.base import Layers
from .models import (
    DynamicsCheckOptions,
    PlannerCheckOptions,
    PolicyCheckOptions,
    check_dynamics,
    check_planner,
    check_policy,
)
from .report import CheckReport
from .settings import SimCheckOptions
from .simulator import check_simulator


class CheckSimConfig(CommandConfig, SimCheckOptions):
    """Config of ``check sim``: the simulator and its options, and how to check it."""

    sim: SimulatorChoice = Field(default_factory=SimulatorChoice,
                                 description="The simulator plugin to check, with its options.")


def check_sim_layers(layers: Layers) -> CheckReport:
    """Resolve :class:`CheckSimConfig` from ``layers`` and check its simulator.

    Raises:
        UserError: a config, plugin name or option that fails.
    """
    resolved = layers.resolve(CheckSimConfig)
    entry, factory, options = resolved.plugins["sim"]
    return check_simulator(factory, options, resolved.config, entry.label, entry.name)


class CheckDynamicsConfig(CommandConfig, DynamicsCheckOptions):
    """Config of ``check dynamics``: the model, and the simulator whose layout it is
    built for."""

    dynamics: DynamicsChoice = Field(default_factory=DynamicsChoice,
                                     description="The dynamics plugin to check, with its "
                                     "options.")
    sim: SimulatorChoice = Field(default_factory=SimulatorChoice,
                                 description="The simulator whose task layout the model is "
                                 "built for.")


class CheckPolicyConfig(CommandConfig, PolicyCheckOptions):
    """Config of ``check policy``: the policy, and the simulator it trains on."""

    policy: PolicyChoice = Field(default_factory=PolicyChoice,
                                 description="The policy plugin to check, with its options.")
    sim: SimulatorChoice = Field(default_factory=SimulatorChoice,
                                 description="The simulator it is trained on.")


class CheckPlannerConfig(CommandConfig, PlannerCheckOptions):
    """Config of ``check planner``: the planner, and the simulator whose task it plans
    for."""

    planner: PlannerChoice = Field(default_factory=PlannerChoice,
                                   description="The planner plugin to check, with its "
                                   "options.")
    sim: SimulatorChoice = Field(default_factory=SimulatorChoice,
                                 description="The simulator whose task and states it plans "
                                 "for.")


def _task(resolved: Resolved) -> Any:
    entry, factory, options = resolved.plugins["sim"]
    try:
        return factory.make_task(options)
    except UserError:
        raise
    except Exception as exc:  # noqa: BLE001
        raise UserError(f"{entry.label} raised in make_task(): "
                        f"{type(exc).__name__}: {exc}") from exc


def _env(resolved: Resolved, num_envs: int, seed: int) -> VectorEnv:
    from ..checks import make_env

    _entry, factory, options = resolved.plugins["sim"]
    return make_env(factory, options, num_envs, seed)


def check_dynamics_layers(layers: Layers) -> CheckReport:
    """Resolve :class:`CheckDynamicsConfig` and check its dynamics plugin on the
    simulator's task layout.

    Raises:
        UserError: a config, plugin name or option that fails, or a simulator whose task
            cannot be built.
    """
    resolved = layers.resolve(CheckDynamicsConfig)
    task = _task(resolved)
    entry, factory, options = resolved.plugins["dynamics"]
    return check_dynamics(factory, options,
                          FullLayout.of_task(task, resolved.entry("sim").name),
                          resolved.config, entry.label)


def check_policy_layers(layers: Layers) -> CheckReport:
    """Resolve :class:`CheckPolicyConfig` and check its policy plugin on the simulator.

    Raises:
        UserError: a config, plugin name or option that fails (a simulator fault is a
            :class:`~lookahead_cli.errors.PluginError`: check the simulator first).
    """
    resolved = layers.resolve(CheckPolicyConfig)
    cfg: CheckPolicyConfig = resolved.config
    entry, factory, options = resolved.plugins["policy"]
    with _env(resolved, cfg.num_envs, cfg.seed) as env:
        return check_policy(factory, options, env, cfg, entry.label)


def check_planner_layers(layers: Layers) -> CheckReport:
    """Resolve :class:`CheckPlannerConfig` and check its planner plugin on the
    simulator's task and states.

    Raises:
        UserError: a config, plugin name or option that fails.
    """
    resolved = layers.resolve(CheckPlannerConfig)
    cfg: CheckPlannerConfig = resolved.config
    entry, factory, options = resolved.plugins["planner"]
    with _env(resolved, cfg.num_envs, cfg.seed) as env:
        return check_planner(factory, options, env, cfg, entry.label)
