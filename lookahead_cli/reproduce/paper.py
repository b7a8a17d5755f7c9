"""The paper's figures, table by table (``shared/paper/model-based-lookahead-in-hand.tex``).

Each constant names the LaTeX label of its table. Average rewards are ``(mean, ±)`` as
printed (the paper does not say whether ± is a standard error or an interval); the
other columns are consecutive successes and average episode length. The dynamics-model
tables (``dynmodel_modular``, ``dynmodel_tendon``) live in
:data:`lookahead_cli.data.report.PAPER`.
"""

from __future__ import annotations

from typing import Any

from ..data.report import PAPER as DYNMODEL

Row = dict[str, Any]


def _row(reward: float, pm: float, successes: float, length: float) -> Row:
    return {"average_reward": reward, "average_reward_pm": pm,
            "consecutive_successes": successes, "episode_length": length}


#: Table ``train_final``: final PPO policies, fully actuated.
TRAIN_FINAL: dict[str, Row] = {
    "cube": _row(8.279, 0.139, 18.1, 539.6),
    "egg": _row(10.998, 0.110, 24.1, 535.6),
    "parallelepiped": _row(2.461, 0.046, 4.3, 432.1),
}

#: Table ``train_tendon``: final PPO policies, under-actuated.
TRAIN_TENDON: dict[str, Row] = {
    "cube": _row(0.449, 0.031, 0.1, 521.5),
    "egg": _row(1.654, 0.159, 1.1, 392.2),
    "parallelepiped": _row(0.501, 0.054, 0.0, 498.4),
}

#: Table ``result_best``: PPO against PPO-MPC (H=2, N=1024, E=2), fully actuated.
RESULT_BEST: dict[tuple[str, str], Row] = {
    ("cube", "ppo-mpc"): _row(9.344, 0.104, 20.4, 539.2),
    ("cube", "ppo"): _row(8.2787, 0.139, 18.1, 539.6),
    ("egg", "ppo-mpc"): _row(12.097, 0.136, 26.6, 547.6),
    ("egg", "ppo"): _row(10.998, 0.110, 24.1, 535.6),
    ("parallelepiped", "ppo-mpc"): _row(2.963, 0.073, 5.3, 477.9),
    ("parallelepiped", "ppo"): _row(2.461, 0.046, 4.3, 432.1),
}

#: Table ``underactuated``: PPO against PPO-MPC, under-actuated.
UNDERACTUATED: dict[tuple[str, str], Row] = {
    ("cube", "ppo-mpc"): _row(0.487, 0.054, 0.1, 527.3),
    ("cube", "ppo"): _row(0.449, 0.031, 0.1, 521.5),
    ("egg", "ppo-mpc"): _row(2.001, 0.183, 1.7, 461.4),
    ("egg", "ppo"): _row(1.654, 0.159, 1.1, 392.2),
    ("parallelepiped", "ppo-mpc"): _row(0.557, 0.033, 0.0, 528.6),
    ("parallelepiped", "ppo"): _row(0.501, 0.054, 0.0, 498.4),
}

#: Table ``weight_cube``: density multipliers on the cube (policy and model of the
#: nominal cube), fully actuated.
WEIGHT_CUBE: dict[tuple[float, str], Row] = {}
for _d, _mpc, _ppo in (
        (0.5, (8.644, 0.143, 18.3, 516.9), (7.459, 0.103, 15.9, 507.9)),
        (1.0, (9.344, 0.104, 20.4, 539.2), (8.279, 0.139, 18.1, 539.6)),
        (2.0, (9.734, 0.168, 21.6, 524.3), (8.615, 0.117, 19.2, 513.6)),
        (4.0, (9.545, 0.169, 21.7, 543.8), (8.563, 0.191, 19.5, 517.7)),
        (8.0, (8.760, 0.162, 20.1, 550.9), (7.969, 0.204, 18.4, 549.8)),
        (16.0, (6.637, 0.181, 15.2, 559.2), (6.177, 0.166, 14.4, 438.5)),
        (32.0, (2.118, 0.096, 5.5, 537.6), (2.105, 0.064, 5.5, 524.0))):
    WEIGHT_CUBE[(_d, "ppo-mpc")] = _row(*_mpc)
    WEIGHT_CUBE[(_d, "ppo")] = _row(*_ppo)

#: Table ``guide``: the cube's policy guided by each object's own model, fully actuated.
GUIDE: dict[tuple[str, str], Row] = {
    ("parallelepiped", "ppo-mpc"): _row(-0.3099, 0.032, 0.5, 419.7),
    ("parallelepiped", "ppo"): _row(-0.441, 0.057, 0.4, 397.8),
    ("egg", "ppo-mpc"): _row(-0.830, 0.025, 0.0, 396.3),
    ("egg", "ppo"): _row(-0.955, 0.014, 0.0, 339.5),
}

#: Table ``runtime-success``: timesteps and runtime (s) per success, fully actuated.
RUNTIME_SUCCESS: dict[tuple[str, str], Row] = {
    ("cube", "ppo-mpc"): {"timesteps_per_success": 29.557, "runtime_per_success_s": 0.857},
    ("cube", "ppo"): {"timesteps_per_success": 33.149, "runtime_per_success_s": 0.623},
    ("egg", "ppo-mpc"): {"timesteps_per_success": 22.556, "runtime_per_success_s": 0.654},
    ("egg", "ppo"): {"timesteps_per_success": 24.896, "runtime_per_success_s": 0.468},
    ("parallelepiped", "ppo-mpc"): {"timesteps_per_success": 113.208,
                                    "runtime_per_success_s": 3.283},
    ("parallelepiped", "ppo"): {"timesteps_per_success": 139.535,
                                "runtime_per_success_s": 2.623},
}

#: The paper's scale of PPO training (section "Obtaining the Policy").
PAPER_ENVS = 8192
PAPER_STEPS_PER_ENV = 50_000
PAPER_SAMPLES = PAPER_ENVS * PAPER_STEPS_PER_ENV  # 409.6 M


def policy_table(actuation: str) -> tuple[str, dict[str, Row]]:
    """``(label, rows)`` of the paper's final-policy table for an actuation."""
    return ("train_final", TRAIN_FINAL) if actuation == "full" else (
        "train_tendon", TRAIN_TENDON)


def eval_table(actuation: str) -> tuple[str, dict[tuple[str, str], Row]]:
    """``(label, rows)`` of the paper's PPO against PPO-MPC table for an actuation."""
    return ("result_best", RESULT_BEST) if actuation == "full" else (
        "underactuated", UNDERACTUATED)


def dynamics_table(actuation: str) -> tuple[str, dict[str, dict[str, float]]]:
    """``(label, rows by object)`` of the paper's dynamics-model table."""
    label = "dynmodel_modular" if actuation == "full" else "dynmodel_tendon"
    return label, {obj: row for (act, obj), row in DYNMODEL.items() if act == actuation}
