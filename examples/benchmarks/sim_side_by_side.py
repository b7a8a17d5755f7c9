"""PyBullet and MuJoCo side by side: speed per core and fall rate on the same actions.

    .venv/bin/python examples/benchmarks/sim_side_by_side.py --envs 16 --steps 300

For each backend, in one run and on the same random actions (``[steps, envs, action]``):

- ``raw``: the plugin's plain loop of its own engine calls (``raw_steps_per_s``);
- ``env``: the vector env with one worker (in this process), episode logic included;

both timed in CPU seconds of this process (``time.process_time``), so the figures are
control steps per CPU second, i.e. per core, and other processes' load disturbs them
less. Printed ratios: MuJoCo's env over PyBullet's env (target >= 5, fully actuated),
and each backend's env over its own raw loop (target >= 0.8 for MuJoCo). Each figure is
the best of ``--repeats`` interleaved measurements.

Then the fall rate: episodes ended by a fall per simulated minute, under fresh uniform
random actions every step and under random actions held for ``--hold`` steps (which move
the fingers far enough to flick the object), with the largest object speed seen. A
factor of more than 2 between the engines is a calibration defect to explain
(issue 15). Options: ``--actuation``, ``--object``, ``--set key=value`` (MuJoCo options).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np


def _parse_sets(items: list[str]) -> dict[str, object]:
    out: dict[str, object] = {}
    for item in items:
        key, _, value = item.partition("=")
        if not key or not _:
            raise SystemExit(f"error: --set takes key=value, got {item!r}")
        out[key] = json.loads(value) if value[:1] in "0123456789-[{tf" else value
    return out


def _env_rate(factory, options, actions: np.ndarray, seed: int) -> float:
    env = factory.make_env(options, actions.shape[1], seed=seed)
    try:
        env.reset(seed=seed)
        for a in actions[:10]:
            env.step(a)
        start = time.process_time()
        for a in actions:
            env.step(a)
        return actions.shape[0] * actions.shape[1] / (time.process_time() - start)
    finally:
        env.close()


def _falls(factory, options, actions: np.ndarray, hold: int, seed: int) -> dict[str, float]:
    env = factory.make_env(options, actions.shape[1], seed=seed)
    try:
        env.reset(seed=seed)
        vel = env.layout.slice("object_linvel")
        falls, top, current = 0, 0.0, actions[0]
        for t, a in enumerate(actions):
            if t % hold == 0:
                current = a
            res = env.step(current)
            falls += int(res.terminated.sum())
            top = max(top, float(np.linalg.norm(res.info["final_state"][:, vel], axis=1).max()))
        minutes = actions.shape[0] * actions.shape[1] * env.control_dt / 60.0
        return {"falls_per_min": falls / minutes, "max_object_speed": top}
    finally:
        env.close()


def main(argv: list[str] | None = None) -> int:
    """Print the figures (and ``--json`` them)."""
    from lookahead_mujoco.plugin import MuJoCoSimulator
    from lookahead_pybullet.plugin import PyBulletSimulator

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, default=16, help="Copies per measurement.")
    parser.add_argument("--steps", type=int, default=300, help="Timed control steps.")
    parser.add_argument("--repeats", type=int, default=2, help="Interleaved measurements.")
    parser.add_argument("--fall-steps", type=int, default=1800,
                        help="Control steps of the fall-rate runs (60 per simulated s).")
    parser.add_argument("--hold", type=int, default=8, help="Steps a held action lasts.")
    parser.add_argument("--actuation", default="full", choices=["full", "under"])
    parser.add_argument("--object", default="cube",
                        choices=["cube", "egg", "parallelepiped"])
    parser.add_argument("--set", dest="sets", action="append", default=[],
                        help="A MuJoCo option, key=value (repeatable).")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true", help="Print one JSON object too.")
    args = parser.parse_args(argv)
    if args.envs < 1 or args.steps < 1 or args.repeats < 1 or args.hold < 1:
        print("error: --envs, --steps, --repeats and --hold must be at least 1",
              file=sys.stderr)
        return 2
    common = {"actuation": args.actuation, "object": args.object}
    backends = {
        "pybullet": (PyBulletSimulator(), common),
        "mujoco": (MuJoCoSimulator(), {**common, **_parse_sets(args.sets)}),
    }
    rng = np.random.default_rng(args.seed)
    size = backends["mujoco"][0].make_task(backends["mujoco"][1]).action_size
    actions = rng.uniform(-1, 1, (args.steps, args.envs, size)).astype(np.float32)
    best: dict[str, dict[str, float]] = {name: {"raw": 0.0, "env": 0.0} for name in backends}
    for _ in range(args.repeats):
        for name, (factory, options) in backends.items():
            raw = factory.raw_steps_per_s(options, args.envs, actions, time.process_time)
            env = _env_rate(factory, options, actions, args.seed)
            best[name]["raw"] = max(best[name]["raw"], raw)
            best[name]["env"] = max(best[name]["env"], env)
    fall_actions = rng.uniform(-1, 1, (args.fall_steps, 4, size)).astype(np.float32)
    falls = {name: {"fresh": _falls(f, o, fall_actions, 1, args.seed),
                    "held": _falls(f, o, fall_actions, args.hold, args.seed)}
             for name, (f, o) in backends.items()}
    report = {
        "envs": args.envs, "steps": args.steps, "actuation": args.actuation,
        "object": args.object, "mujoco_options": _parse_sets(args.sets),
        "cpu_steps_per_s": best,
        "ratio_mujoco_env_to_pybullet_env": best["mujoco"]["env"] / best["pybullet"]["env"],
        "ratio_mujoco_raw_to_pybullet_raw": best["mujoco"]["raw"] / best["pybullet"]["raw"],
        "ratio_env_to_raw": {n: b["env"] / b["raw"] for n, b in best.items()},
        "falls": falls,
    }
    print(f"{'':10} {'raw steps/cpu-s':>16} {'env steps/cpu-s':>16} {'env/raw':>8}")
    for name, b in best.items():
        print(f"{name:10} {b['raw']:16.0f} {b['env']:16.0f} {b['env'] / b['raw']:8.2f}")
    print(f"mujoco / pybullet: env {report['ratio_mujoco_env_to_pybullet_env']:.2f} "
          f"(target >= 5), raw {report['ratio_mujoco_raw_to_pybullet_raw']:.2f}")
    for name, f in falls.items():
        print(f"{name:10} falls/min: fresh actions {f['fresh']['falls_per_min']:.2f}, "
              f"held {args.hold} steps {f['held']['falls_per_min']:.2f}; max object speed "
              f"{max(f['fresh']['max_object_speed'], f['held']['max_object_speed']):.2f} m/s")
    if args.json:
        print(json.dumps(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
