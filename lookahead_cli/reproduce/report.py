"""The study report: every stage's table with the paper's figures beside ours.

Sections (each cites the paper's table by its LaTeX label and gives the command that
produced our figures): policy results (``train_final``, ``train_tendon``), dynamics-model
errors (``dynmodel_modular``, ``dynmodel_tendon``), PPO against PPO-MPC (``result_best``,
``underactuated``), density generalization (``weight_cube``), cross-object guiding
(``guide``), runtime per success (``runtime-success``) and the cost grid.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from ..metrics import format_mean_ci
from ..sweeps.tables import show_value
from . import paper
from .runner import StageResult

METHODS = ("ppo-mpc", "ppo")
METHOD_NAMES = {"ppo-mpc": "PPO-MPC", "ppo": "PPO"}
MAE_KEYS = (("joint_pos", "joint pos (rad)"), ("joint_vel", "joint vel (rad/s)"),
            ("object_pos", "object pos (m)"), ("object_quat", "orientation"),
            ("object_linvel", "object vel (m/s)"))


def _read(path: Path) -> dict[str, Any] | None:
    try:
        return json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError):
        return None


def _n(value: Any, digits: int = 3, none: str = "–") -> str:
    if value is None:
        return none
    if isinstance(value, float) and not math.isfinite(value):
        return "inf" if value > 0 else "nan"
    return f"{value:.{digits}f}"


def _ours_reward(row: dict[str, Any] | None) -> str:
    return "–" if not row else format_mean_ci(row["average_reward"])


def _paper_reward(row: dict[str, Any] | None) -> str:
    return "–" if not row else f"{row['average_reward']:.3f} ± {row['average_reward_pm']:.3f}"


def _table(head: list[str], lines: list[list[str]]) -> str:
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    out += ["| " + " | ".join(cells) + " |" for cells in lines]
    return "\n".join(out)


def _rel(path: Path, root: Path) -> str:
    try:
        return str(Path(path).relative_to(root))
    except ValueError:
        return str(path)


class Collector:
    """Reads the finished stages' reports and builds the study's sections."""

    def __init__(self, results: list[StageResult], root: Path) -> None:
        self.root = Path(root)
        self.by_table: dict[str, list[tuple[StageResult, dict[str, Any]]]] = {}
        for res in results:
            rep = _read(res.stage.dir / "report.json")
            if rep is not None and res.action in ("skipped", "ran", "resumed"):
                self.by_table.setdefault(res.stage.table, []).append((res, rep))
        self.sections: list[dict[str, Any]] = []
        self.markdown: list[str] = []

    def _stage_of(self, res: StageResult) -> tuple[str, str, str]:
        parts = res.stage.id.split("/")[0].rsplit("-", 1)
        return parts[0], parts[1], res.stage.command_line()

    def add(self, key: str, title: str, label: str | None, rows: list[dict[str, Any]],
            table: str, commands: list[str], plots: list[Path], note: str = "") -> None:
        self.sections.append({"key": key, "title": title, "paper_table": label,
                              "rows": rows, "commands": commands,
                              "plots": [_rel(p, self.root) for p in plots if p.exists()],
                              "note": note})
        cite = f" (paper: table `{label}`)" if label else ""
        md = [f"## {title}{cite}", "", table, ""]
        if note:
            md += [note, ""]
        md += ["Produced by:", ""] + [f"    {c}" for c in commands] + [""]
        md += [f"![{title}]({_rel(p, self.root)})" for p in plots if p.exists()]
        self.markdown.append("\n".join(md).rstrip() + "\n")

    # -- sections -------------------------------------------------------------------

    def policy(self, plan_eval: dict[tuple[str, str], dict[str, Any]]) -> None:
        for act in ("full", "under"):
            entries = [(r, rep) for r, rep in self.by_table.get("policy", [])
                       if self._stage_of(r)[1] == act]
            if not entries:
                continue
            label, ref = paper.policy_table(act)
            rows, lines, cmds, plots = [], [], [], []
            for res, rep in entries:
                obj = self._stage_of(res)[0]
                ppo = next((r for r in (plan_eval.get((obj, act)) or {}).get("rows", [])
                            if r["method"] == "ppo"), None)
                p = ref.get(obj)
                rows.append({"object": obj, "actuation": act, "training": {
                    k: rep.get(k) for k in ("steps", "wall_s", "episode_reward",
                                            "average_reward", "consecutive_successes",
                                            "episode_length")},
                    "evaluation": ppo, "paper": p})
                lines.append([obj, str(rep.get("steps")), _n(rep.get("average_reward")),
                              _ours_reward(ppo), _paper_reward(p),
                              _n(rep.get("consecutive_successes"), 1),
                              _n(ppo and ppo["consecutive_successes"], 1),
                              _n(p and p["consecutive_successes"], 1),
                              _n(rep.get("episode_length"), 1),
                              _n(ppo and ppo["episode_length"], 1),
                              _n(p and p["episode_length"], 1)])
                cmds.append(res.stage.command_line())
                plots.append(res.stage.dir / "learning_curve.png")
            head = ["Object", "Steps", "Avg reward (training)", "Avg reward (eval)",
                    "Paper", "Successes (training)", "Successes (eval)", "Paper",
                    "Length (training)", "Length (eval)", "Paper"]
            self.add(f"policy_{act}", f"Policy results, {_act(act)}", label, rows,
                     _table(head, lines), cmds, plots,
                     "Training: the last logged averages of train-policy (recent episodes, "
                     "sampled actions). Eval: plan-eval's PPO row (mean action, same starts "
                     "as PPO-MPC). Paper: 8192 environments, 409.6 M samples.")

    def dynamics(self) -> None:
        for act in ("full", "under"):
            entries = [(r, rep) for r, rep in self.by_table.get("dynamics", [])
                       if self._stage_of(r)[1] == act]
            if not entries:
                continue
            label, ref = paper.dynamics_table(act)
            rows, lines, cmds, plots = [], [], [], []
            for res, rep in entries:
                obj = self._stage_of(res)[0]
                p = ref.get(obj)
                mae = rep["test"]["mae"]
                rows.append({"object": obj, "actuation": act, "model": rep.get("dynamics"),
                             "train_rmse": rep["train"]["rmse"], "test_rmse": rep["test"]["rmse"],
                             "test_mae": mae, "open_loop": rep.get("open_loop"), "paper": p})
                lines.append([f"{obj} ({rep.get('dynamics')})", _n(rep["train"]["rmse"], 4),
                              _n(rep["test"]["rmse"], 4),
                              *(_n(mae.get(k), 4) for k, _ in MAE_KEYS)])
                if p is not None:
                    lines.append([f"{obj} paper", _n(p["train"], 4), _n(p["test"], 4),
                                  *(_n(p.get(k), 4) for k, _ in MAE_KEYS)])
                cmds.append(res.stage.command_line())
                plots.append(res.stage.dir / "trajectory.png")
            head = ["Object", "RMSE train", "RMSE test", *(f"MAE {h}" for _, h in MAE_KEYS)]
            self.add(f"dynamics_{act}", f"Dynamics-model errors, {_act(act)}", label, rows,
                     _table(head, lines), cmds, plots,
                     "RMSE over every state value except the previous action; MAE per "
                     "component on the test set (orientation in quaternion components; the "
                     "paper does not give its unit).")

    def plan_eval(self) -> dict[tuple[str, str], dict[str, Any]]:
        found: dict[tuple[str, str], dict[str, Any]] = {}
        for act in ("full", "under"):
            entries = [(r, rep) for r, rep in self.by_table.get("plan_eval", [])
                       if self._stage_of(r)[1] == act]
            if not entries:
                continue
            label, ref = paper.eval_table(act)
            rows, lines, cmds, plots = [], [], [], []
            for res, rep in entries:
                obj = self._stage_of(res)[0]
                found[(obj, act)] = rep
                rows += self._method_rows(rep["rows"], ref, obj, lines, {"object": obj})
                diff = rep["gain"]["average_reward_difference"]
                rows[-2]["gain"] = rep["gain"]
                lines[-2][0] += f" (gain {format_mean_ci(diff)})"
                cmds.append(res.stage.command_line())
                plots.append(res.stage.dir / "plan_eval.png")
            self.add(f"plan_eval_{act}", f"PPO against PPO-MPC, {_act(act)}", label, rows,
                     _table(_eval_head("Object / method"), lines), cmds, plots,
                     _settings_note(entries[0][1].get("settings", {})))
        return found

    def _method_rows(self, ours: list[dict[str, Any]], ref: dict, key: Any,
                     lines: list[list[str]], extra: dict[str, Any]) -> list[dict[str, Any]]:
        rows = []
        for method in METHODS:
            row = next((r for r in ours if r.get("method") == method), None)
            p = ref.get((key, method))
            rows.append({**extra, "method": method, "ours": row, "paper": p})
            label = " ".join(show_value(v) for v in extra.values())
            lines.append([f"{label} {METHOD_NAMES[method]}", _ours_reward(row),
                          _paper_reward(p), _n(row and row["consecutive_successes"], 1),
                          _n(p and p["consecutive_successes"], 1),
                          _n(row and row["episode_length"], 1),
                          _n(p and p["episode_length"], 1)])
        return rows

    def density(self) -> None:
        for res, rep in self.by_table.get("density", []):
            obj, act, cmd = self._stage_of(res)
            ref = paper.WEIGHT_CUBE if (obj, act) == ("cube", "full") else {}
            rows, lines = [], []
            for value in rep.get("settings", {}).get("values", []):
                mine = [r for r in rep["rows"] if r.get("density") == value]
                rows += self._method_rows(mine, ref, float(value), lines,
                                          {"density": value})
            self.add(f"density_{obj}_{act}", f"Density generalization, {obj}, {_act(act)}",
                     "weight_cube" if ref else None, rows,
                     _table(_eval_head("Density / method"), lines), [cmd],
                     [res.stage.dir / "generalize.png"],
                     "Policy and model trained on the nominal density.")

    def guide(self) -> None:
        for act in ("full", "under"):
            entries = [(r, rep) for r, rep in self.by_table.get("guide", [])
                       if self._stage_of(r)[1] == act]
            if not entries:
                continue
            ref = paper.GUIDE if act == "full" else {}
            rows, lines, cmds = [], [], []
            policy_obj = self._stage_of(entries[0][0])[0]
            for res, rep in entries:
                obj = rep["settings"]["values"][0]
                mine = [r for r in rep["rows"] if r.get("object") == obj]
                rows += self._method_rows(mine, ref, obj, lines, {"object": obj})
                cmds.append(res.stage.command_line())
            self.add(f"guide_{act}", f"Cross-object guiding: the {policy_obj}'s policy, "
                     f"{_act(act)}", "guide" if ref else None, rows,
                     _table(_eval_head("Object / method"), lines), cmds,
                     [r.stage.dir / "generalize.png" for r, _ in entries],
                     f"The policy trained on the {policy_obj}, guided by each object's own "
                     "dynamics model (PPO: that policy alone).")

    def runtime(self, plan_eval: dict[tuple[str, str], dict[str, Any]]) -> None:
        for act in ("full", "under"):
            keys = [k for k in plan_eval if k[1] == act]
            if not keys:
                continue
            ref = paper.RUNTIME_SUCCESS if act == "full" else {}
            rows, lines = [], []
            for obj, _ in keys:
                for method in METHODS:
                    row = next((r for r in plan_eval[(obj, act)]["rows"]
                                if r["method"] == method), None) or {}
                    p = ref.get((obj, method)) or {}
                    rows.append({"object": obj, "method": method,
                                 "ours": {k: row.get(k) for k in (
                                     "timesteps_per_success", "runtime_per_success_s",
                                     "seconds_per_step")}, "paper": p or None})
                    lines.append([f"{obj} {METHOD_NAMES[method]}",
                                  _n(row.get("timesteps_per_success"), 3, "inf"),
                                  _n(p.get("timesteps_per_success"), 3),
                                  _n(row.get("runtime_per_success_s"), 3, "inf"),
                                  _n(p.get("runtime_per_success_s"), 3),
                                  _n(row.get("seconds_per_step"), 4)])
            cmds = [r.stage.command_line() for r, _ in self.by_table.get("plan_eval", [])
                    if self._stage_of(r)[1] == act]
            head = ["Object / method", "Timesteps / success", "Paper",
                    "Runtime / success (s)", "Paper", "s / step (1 env)"]
            self.add(f"runtime_{act}", f"Runtime per success, {_act(act)}",
                     "runtime-success" if ref else None, rows, _table(head, lines), cmds, [],
                     f"Timesteps per success: {_max_steps(plan_eval, keys)} (the episode "
                     "limit; paper 600) / consecutive successes (inf: none); runtime per "
                     "success: that times the measured seconds per step with one "
                     "environment (controller plus simulator, this machine).")

    def cost(self) -> None:
        from ..sweeps.cost import cost_markdown

        for res, rep in self.by_table.get("cost", []):
            obj, act, cmd = self._stage_of(res)
            self.add(f"cost_{obj}_{act}", f"Cost of PPO-MPC over (H, N, E), {obj}, "
                     f"{_act(act)}", "runtime-success" if act == "full" else None, rep["rows"],
                     cost_markdown(rep["rows"]).rstrip(), [cmd], [res.stage.dir / "cost.png"],
                     "The paper times PPO and PPO-MPC settings with one environment "
                     "(iterations per second) and reports runtime per success.")


def _max_steps(plan_eval: dict[tuple[str, str], dict[str, Any]],
               keys: list[tuple[str, str]]) -> str:
    steps = sorted({plan_eval[k].get("settings", {}).get("max_episode_steps") for k in keys},
                   key=str)
    return "/".join(str(s) for s in steps)


def _act(act: str) -> str:
    return "fully actuated" if act == "full" else "under-actuated"


def _eval_head(first: str) -> list[str]:
    return [first, "Avg reward", "Paper", "Consecutive successes", "Paper",
            "Episode length", "Paper"]


def _settings_note(s: dict[str, Any]) -> str:
    if not s:
        return ""
    return (f"H={s.get('horizon')}, N={s.get('trajectories')}, E={s.get('elites')}; "
            f"{s.get('episodes')} episodes per method on the same starts (seed "
            f"{s.get('seed')}), at most {s.get('max_episode_steps')} steps. Average reward: "
            "mean ± half-width of the 95% interval over episodes.")


def build(results: list[StageResult], root: Path, profile: dict[str, Any],
          command: str) -> tuple[dict[str, Any], str]:
    """The study report as ``(JSON object, Markdown)``."""
    col = Collector(results, root)
    found = col.plan_eval()
    sections_pe, md_pe = col.sections[:], col.markdown[:]
    col.sections, col.markdown = [], []
    col.policy(found)
    col.dynamics()
    col.sections += sections_pe
    col.markdown += md_pe
    col.density()
    col.guide()
    col.runtime(found)
    col.cost()
    stages = [r.to_dict() for r in results]
    ran = sum(r.action in ("ran", "resumed") for r in results)
    skipped = sum(r.action == "skipped" for r in results)
    report = {"study_dir": str(root), "profile": profile.get("name"), "command": command,
              "stages": stages, "ran": ran, "skipped": skipped,
              "sections": col.sections}
    head = [f"# Study report: profile `{profile.get('name')}`", "",
            f"Objects {', '.join(profile.get('objects', []))}; actuations "
            f"{', '.join(profile.get('actuations', []))}. Produced by:", "",
            f"    {command}", "",
            f"Stages: {len(results)} ({ran} run, {skipped} skipped as unchanged).", "",
            _table(["Stage", "Action", "Seconds"],
                   [[r.stage.id, r.action, _n(r.seconds, 1)] for r in results]), ""]
    return report, "\n".join(head) + "\n" + "\n".join(col.markdown)
