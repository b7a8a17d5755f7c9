"""The dynamics-model report: the paper's error table, open-loop errors, as Markdown.

The paper's values (Lopes et al., tables "Modular Dynamic Model for fully-actuated
system" and "Dynamic Model for the under-actuated system") are printed beside this run's
when the dataset's object and actuation match one of their rows. The paper does not say
the unit of its orientation error; its values are compared with ours in quaternion
components (we also give the rotation angle in radians).
"""

from __future__ import annotations

from typing import Any

from .model_errors import UNITS
from .schema import sim_summary

#: Paper rows: (actuation, object) -> RMSE train, RMSE test, MAE joint pos (rad),
#: joint vel (rad/s), object pos (m), orientation (unit not given), object vel (m/s).
PAPER: dict[tuple[str, str], dict[str, float]] = {
    ("full", "cube"): dict(train=0.1290, test=0.1415, joint_pos=0.0529, joint_vel=0.1211,
                           object_pos=0.0189, object_quat=0.0694, object_linvel=0.0922),
    ("full", "egg"): dict(train=0.1573, test=0.1645, joint_pos=0.0438, joint_vel=0.1482,
                          object_pos=0.0083, object_quat=0.0657, object_linvel=0.1179),
    ("full", "parallelepiped"): dict(train=0.1160, test=0.1301, joint_pos=0.0520,
                                     joint_vel=0.1137, object_pos=0.0151, object_quat=0.0696,
                                     object_linvel=0.0999),
    ("under", "cube"): dict(train=0.0899, test=0.1002, joint_pos=0.0346, joint_vel=0.0813,
                            object_pos=0.0125, object_quat=0.0456, object_linvel=0.0677),
    ("under", "egg"): dict(train=0.1062, test=0.1099, joint_pos=0.0460, joint_vel=0.0930,
                           object_pos=0.0137, object_quat=0.0444, object_linvel=0.0675),
    ("under", "parallelepiped"): dict(train=0.0840, test=0.0855, joint_pos=0.0353,
                                      joint_vel=0.0664, object_pos=0.0090,
                                      object_quat=0.0372, object_linvel=0.0459),
}

#: Columns of the error table: (key in the MAE dict, heading).
COLUMNS = (
    ("joint_pos", "joint pos (rad)"),
    ("joint_vel", "joint vel (rad/s)"),
    ("object_pos", "object pos (m)"),
    ("object_quat", "orientation (quat. comp.)"),
    ("orientation_rad", "orientation (rad)"),
    ("object_linvel", "object vel (m/s)"),
    ("object_angvel", "object ang. vel (rad/s)"),
)


def paper_row(attrs: dict[str, Any]) -> dict[str, float] | None:
    """The paper's row for the dataset's actuation and object, if it has one."""
    actuation = str(attrs.get("actuation", "")).lower()
    actuation = {"fully": "full", "fully-actuated": "full", "under-actuated": "under",
                 "tendon": "under"}.get(actuation, actuation)
    obj = str(attrs.get("object", "")).lower()
    return PAPER.get((actuation, obj))


def _f(value: Any, spec: str = ".4f") -> str:
    return "–" if value is None else format(float(value), spec)


def markdown(report: dict[str, Any]) -> str:
    """The report of ``fit-dynamics`` as Markdown."""
    mae = report["test"]["mae"]
    cols = [(k, h) for k, h in COLUMNS if k in mae]
    d = report["dataset"]
    fit, split = report["fit"], report["split"]
    keys = ("epochs", "best_epoch", "stopped", "steps", "seconds", "num_parameters",
            "best_val_loss")
    if all(k in fit for k in keys):
        fit_line = (f"Fit: {fit['epochs']} epochs (best {fit['best_epoch']}, stopped: "
                    f"{fit['stopped']}), {fit['steps']} steps, {fit['seconds']:.1f} s, "
                    f"{fit['num_parameters']} parameters; best validation loss "
                    f"{fit['best_val_loss']:.5f} (normalised-delta MSE).")
    else:  # another plugin's summary
        fit_line = "Fit: " + ", ".join(f"{k} {v}" for k, v in fit.items()) + "."
    lines = [
        f"# fit-dynamics: `{report['dynamics']}` on `{d['path']}`",
        "",
        f"Dataset: {d['num_transitions']} transitions, {d['num_episodes']} episodes; "
        f"simulator {sim_summary(d.get('simulator', '?'), d)}; policy "
        f"{d.get('policy', '?')}. Split by episode "
        f"(seed {split['seed']}): train {split['train_transitions']}, val "
        f"{split['val_transitions']}, test {split['test_transitions']} transitions.",
        "",
        fit_line,
        "",
        "## Errors",
        "",
        "| | RMSE train | RMSE test | " + " | ".join(h for _, h in cols) + " |",
        "|---|---|---|" + "---|" * len(cols),
        f"| this run | {_f(report['train']['rmse'])} | {_f(report['test']['rmse'])} | "
        + " | ".join(_f(mae.get(k)) for k, _ in cols) + " |",
    ]
    base = report.get("baseline_no_change")
    if base:
        lines.append(f"| no change (baseline) | {_f(base['train']['rmse'])} | "
                     f"{_f(base['test']['rmse'])} | "
                     + " | ".join(_f(base['test']['mae'].get(k)) for k, _ in cols) + " |")
    paper = report.get("paper")
    if paper:
        lines.append(f"| paper ({paper['label']}) | {_f(paper['train'])} | "
                     f"{_f(paper['test'])} | "
                     + " | ".join(_f(paper.get(k)) for k, _ in cols) + " |")
    lines += [
        "",
        "RMSE over every state value except `prev_action` (the next state's previous "
        "action is the action itself), in the state's units; MAE per component on the "
        "test set. Orientation: mean absolute quaternion-component error, and mean "
        "rotation angle between predicted and true orientation (rad). The baseline "
        "predicts that nothing moves (next state = state).",
        "",
        "## Open loop (held-out episodes)",
        "",
        "| steps | windows | RMSE | " + " | ".join(h for _, h in cols) + " |",
        "|---|---|---|" + "---|" * len(cols),
    ]
    for k, row in report["open_loop"].items():
        if not row.get("transitions"):
            lines.append(f"| {k} | 0 | – | " + " | ".join("–" for _ in cols) + " |")
            continue
        lines.append(f"| {k} | {row['transitions']} | {_f(row['rmse'])} | "
                     + " | ".join(_f(row['mae'].get(c)) for c, _ in cols) + " |")
    lines += ["", f"Predicted against true trajectories of held-out episode "
              f"{report['plot_episode']}: `{report['plot']}`", "",
              f"![trajectories]({report['plot']})", ""]
    return "\n".join(lines)


def units() -> dict[str, str]:
    """Units of the report's error values."""
    return dict(UNITS)
