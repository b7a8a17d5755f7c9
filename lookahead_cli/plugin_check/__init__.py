"""``lookahead check``: installed plugins checked against their contracts, beyond shapes.

The project's counterpart of gymnasium's ``check_env``: :mod:`.simulator` (reward,
success and terminated against the task, ``final_state``, goals, episode statistics,
same-seed determinism, datasets), :mod:`.models` (dynamics models, policies, planners),
:mod:`.report` (what a check reports), :mod:`.layers` (each check's config from a
command's layers).
"""

from .layers import (
    CheckDynamicsConfig,
    CheckPlannerConfig,
    CheckPolicyConfig,
    CheckSimConfig,
    check_dynamics_layers,
    check_planner_layers,
    check_policy_layers,
    check_sim_layers,
)
from .models import (
    DynamicsCheckOptions,
    PlannerCheckOptions,
    PolicyCheckOptions,
    check_dynamics,
    check_planner,
    check_policy,
)
from .report import CheckReport, CheckResult
from .settings import SimCheckOptions
from .simulator import check_simulator

__all__ = [
    "CheckDynamicsConfig", "CheckPlannerConfig", "CheckPolicyConfig", "CheckReport",
    "CheckResult", "CheckSimConfig", "DynamicsCheckOptions", "PlannerCheckOptions",
    "PolicyCheckOptions", "SimCheckOptions", "check_dynamics", "check_dynamics_layers",
    "check_planner", "check_planner_layers", "check_policy", "check_policy_layers",
    "check_sim_layers", "check_simulator",
]
