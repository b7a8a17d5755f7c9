"""The stages of a study, in order, from its profile.

For each actuation and each object (``<study>/<object>-<actuation>/``)::

    train-policy -> [collect] -> fit-dynamics -> plan-eval
                                              -> generalize-density   (density_objects)
                                              -> benchmark-cost       (cost.enabled)

then, per actuation, ``<policy_object>-<actuation>/guide-<object>``: the policy of
``generalize.policy_object`` guided by each other object's model (cross-object).
``collect`` runs only with ``dataset.source: collect``; otherwise fit-dynamics reads the
transitions that train-policy kept.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..data.merge import merge_datasets
from ..stages.collect import CollectConfig
from ..stages.fit import FitDynamicsConfig
from ..stages.plan_eval import PlanEvalConfig
from ..stages.train import TrainPolicyConfig
from ..sweeps.cost import CostConfig
from ..sweeps.generalize import GeneralizeConfig
from .profile import StudyProfile
from .stages import Input, Stage

TRANSITIONS = "transitions.h5"
MERGED = "transitions-merged.h5"


def training_dataset(train_dir: Path, make: bool) -> Path:
    """The transitions a train-policy run kept, as one file.

    A resumed run keeps one file per session (``transitions.h5``,
    ``transitions-<step>.h5``); they are merged into ``transitions-merged.h5`` (when
    ``make``) and that file is the dataset.
    """
    files = sorted(Path(train_dir).glob("transitions*.h5"))
    files = [f for f in files if f.name != MERGED]
    if len(files) <= 1:
        return Path(train_dir) / TRANSITIONS
    merged = Path(train_dir) / MERGED
    if make and not merged.exists():
        merge_datasets(files, merged)
    return merged


def _common(cfg: StudyProfile) -> dict[str, Any]:
    return {"seed": cfg.seed, "device": cfg.device}


def _sim(cfg: StudyProfile, obj: str, act: str, **extra: Any) -> dict[str, Any]:
    return {"name": cfg.sim.name,
            "options": {**cfg.sim.options, "object": obj, "actuation": act, **extra}}


def _planner(cfg: StudyProfile) -> dict[str, Any]:
    e = cfg.evaluate
    return {"name": "lookahead", "options": {"horizon": e.horizon,
                                             "trajectories": e.trajectories,
                                             "elites": e.elites}}


def _policy_input(train: Stage) -> Input:
    return Input(train.dir, "policy_run", hashed=train.dir / "policy")


def _dynamics_input(fit: Stage) -> Input:
    return Input(fit.dir, "dynamics_run", hashed=fit.dir / "model")


def object_stages(cfg: StudyProfile, root: Path, obj: str, act: str) -> dict[str, Stage]:
    """The stages of one object and actuation, by name."""
    base = Path(root) / f"{obj}-{act}"
    tag = f"{obj}-{act}"
    out: dict[str, Stage] = {}
    keep = cfg.dataset.source == "training"
    t = cfg.train
    train = Stage(
        id=f"{tag}/train-policy", command="train-policy", dir=base / "train-policy",
        model=TrainPolicyConfig, resumable=True, table="policy",
        config={**_common(cfg), "sim": _sim(cfg, obj, act, num_workers=t.workers),
                "policy": t.policy.model_dump(mode="json"), "num_envs": t.num_envs,
                "steps": t.steps, "keep_transitions": keep,
                "max_transitions": t.max_transitions,
                # None leaves train-policy's own default (1 learner thread) in place
                **({"torch_threads": t.torch_threads} if t.torch_threads else {})},
        outputs=["policy", "report.json"] + ([TRANSITIONS] if keep else []))
    out["train-policy"] = train
    if keep:
        dataset = Input(train.dir / TRANSITIONS, "dataset",
                        resolve=lambda make, d=train.dir: training_dataset(d, make))
        data_up = [train.id]
    else:
        d = cfg.dataset
        collect = Stage(
            id=f"{tag}/collect", command="collect", dir=base / "collect",
            model=CollectConfig, inherited=("sim",), inputs={"policy": _policy_input(train)},
            upstream=[train.id], outputs=[TRANSITIONS, "report.json"], table="dataset",
            config={**_common(cfg), "transitions": d.transitions, "noise": d.noise,
                    "num_envs": d.num_envs, "workers": d.workers})
        out["collect"] = collect
        dataset = Input(collect.dir / TRANSITIONS, "dataset")
        data_up = [collect.id]
    choice = (cfg.fit.full if act == "full" else cfg.fit.under).model_dump(mode="json")
    if cfg.fit.epochs is not None:
        choice["options"] = {**choice["options"], "max_epochs": cfg.fit.epochs}
    fit = Stage(
        id=f"{tag}/fit-dynamics", command="fit-dynamics", dir=base / "fit-dynamics",
        model=FitDynamicsConfig, inputs={"dataset": dataset},
        upstream=data_up, outputs=["model", "report.json"], table="dynamics",
        config={**_common(cfg), "dynamics": choice, "torch_threads": cfg.fit.torch_threads})
    out["fit-dynamics"] = fit
    arts = {"policy": _policy_input(train), "dynamics": _dynamics_input(fit)}
    ups = [train.id, fit.id]
    e = cfg.evaluate
    out["plan-eval"] = Stage(
        id=f"{tag}/plan-eval", command="plan-eval", dir=base / "plan-eval",
        model=PlanEvalConfig, inputs=dict(arts), upstream=ups, table="plan_eval",
        config={**_common(cfg), "planner": _planner(cfg), "episodes": e.episodes,
                "num_envs": e.num_envs, "timing_steps": e.timing_steps})
    g = cfg.generalize
    if g.density and obj in g.density_objects:
        out["generalize-density"] = Stage(
            id=f"{tag}/generalize-density", command="generalize",
            dir=base / "generalize-density", model=GeneralizeConfig, inputs=dict(arts),
            upstream=ups, resumable=True, table="density",
            config={**_common(cfg), "planner": _planner(cfg), "density": list(g.density),
                    "episodes": g.episodes, "num_envs": g.num_envs,
                    "sweep": {"workers": g.workers}})
    c = cfg.cost
    if c.enabled:
        out["benchmark-cost"] = Stage(
            id=f"{tag}/benchmark-cost", command="benchmark cost", dir=base / "benchmark-cost",
            model=CostConfig, inputs=dict(arts), upstream=ups, resumable=True, table="cost",
            config={**_common(cfg), "horizon": list(c.horizon),
                    "trajectories": list(c.trajectories), "elites": list(c.elites),
                    "episodes": c.episodes, "num_envs": c.num_envs,
                    "timing_steps": c.timing_steps,
                    "sweep": {"workers": c.workers, "torch_threads": 1}})
    return out


def guide_stages(cfg: StudyProfile, root: Path, act: str,
                 per_object: dict[str, dict[str, Stage]]) -> list[Stage]:
    """Cross-object guiding: ``policy_object``'s policy with each other object's model."""
    g = cfg.generalize
    if not g.cross_object or g.policy_object not in per_object:
        return []
    train = per_object[g.policy_object]["train-policy"]
    stages = []
    for obj, own in per_object.items():
        if obj == g.policy_object:
            continue
        fit = own["fit-dynamics"]
        stages.append(Stage(
            id=f"{g.policy_object}-{act}/guide-{obj}", command="generalize",
            dir=Path(root) / f"{g.policy_object}-{act}" / f"guide-{obj}",
            model=GeneralizeConfig, resumable=True, table="guide",
            inputs={"policy": _policy_input(train), "dynamics": _dynamics_input(fit)},
            upstream=[train.id, fit.id],
            config={**_common(cfg), "planner": _planner(cfg), "object": [obj],
                    "policy_object": g.policy_object, "episodes": g.episodes,
                    "num_envs": g.num_envs, "sweep": {"workers": g.workers}}))
    return stages


def plan_study(cfg: StudyProfile, root: Path) -> list[Stage]:
    """Every stage of the study in the order it runs."""
    stages: list[Stage] = []
    for act in cfg.actuations:
        per_object = {}
        for obj in cfg.objects:
            per_object[obj] = object_stages(cfg, root, obj, act)
            stages.extend(per_object[obj].values())
        stages.extend(guide_stages(cfg, root, act, per_object))
    return stages
