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

Then the fall rate: episodes ended by a fall per simulated minute over ``--fall-envs``
copies x ``--fall-steps`` control steps, under fresh uniform random actions every step and
under random actions held for ``--hold`` steps (which move the fingers far enough to flick
the object), with the fall counts, the largest object speed seen and the joints' speeds
at the step ends (the wrist's apart: it moves the palm under the object). A factor of more
than 2 between the engines is a calibration defect to explain (issue 15). Options:
``--actuation``, ``--object``, ``--set key=value`` (MuJoCo options), ``--falls-only``
(skip the speed part), ``--backend`` (one engine only, e.g. to try MuJoCo settings
against a PyBullet figure measured once on the same seed)::

    .venv/bin/python examples/benchmarks/sim_side_by_side.py --falls-only \
        --fall-envs 32 --fall-steps 3600 --set wrist_kv=1.0   # the wrist before issue 15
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
    """Falls per simulated minute under these actions (each held ``hold`` steps), the
    largest object speed, and the joints' speeds at the step ends: the mean and largest
    of the wrist's (the first joint) and the mean of the other joints'."""
    env = factory.make_env(options, actions.shape[1], seed=seed)
    try:
        env.reset(seed=seed)
        vel = env.layout.slice("object_linvel")
        joint_vel = env.layout.slice("joint_vel")
        falls, top, current = 0, 0.0, actions[0]
        speeds = []
        for t, a in enumerate(actions):
            if t % hold == 0:
                current = a
            res = env.step(current)
            falls += int(res.terminated.sum())
            final = res.info["final_state"]
            top = max(top, float(np.linalg.norm(final[:, vel], axis=1).max()))
            speeds.append(np.abs(final[:, joint_vel]))
        minutes = actions.shape[0] * actions.shape[1] * env.control_dt / 60.0
        speed = np.concatenate(speeds)
        return {"falls_per_min": falls / minutes, "falls": falls, "minutes": minutes,
                "max_object_speed": top, "mean_wrist_speed": float(speed[:, 0].mean()),
                "max_wrist_speed": float(speed[:, 0].max()),
                "mean_finger_speed": float(speed[:, 1:].mean())}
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
    parser.add_argument("--fall-envs", type=int, default=4,
                        help="Copies of the fall-rate runs.")
    parser.add_argument("--hold", type=int, default=8, help="Steps a held action lasts.")
    parser.add_argument("--actuation", default="full", choices=["full", "under"])
    parser.add_argument("--object", default="cube",
                        choices=["cube", "egg", "parallelepiped"])
    parser.add_argument("--set", dest="sets", action="append", default=[],
                        help="A MuJoCo option, key=value (repeatable).")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--falls-only", action="store_true",
                        help="Measure the fall rates only (no speed figures).")
    parser.add_argument("--backend", default="both", choices=["both", "pybullet", "mujoco"],
                        help="Which engines to run.")
    parser.add_argument("--json", action="store_true", help="Print one JSON object too.")
    args = parser.parse_args(argv)
    counts = (args.envs, args.steps, args.repeats, args.hold, args.fall_envs, args.fall_steps)
    if min(counts) < 1:
        print("error: --envs, --steps, --repeats, --hold, --fall-envs and --fall-steps must "
              "be at least 1", file=sys.stderr)
        return 2
    common = {"actuation": args.actuation, "object": args.object}
    backends = {
        "pybullet": (PyBulletSimulator(), common),
        "mujoco": (MuJoCoSimulator(), {**common, **_parse_sets(args.sets)}),
    }
    size = backends["mujoco"][0].make_task(backends["mujoco"][1]).action_size
    if args.backend != "both":
        backends = {args.backend: backends[args.backend]}
    report: dict[str, object] = {
        "envs": args.envs, "steps": args.steps, "actuation": args.actuation,
        "object": args.object, "mujoco_options": _parse_sets(args.sets)}
    if not args.falls_only:
        actions = np.random.default_rng(args.seed).uniform(
            -1, 1, (args.steps, args.envs, size)).astype(np.float32)
        report.update(_speed(backends, actions, args.repeats, args.seed))
    # a stream of its own: the fall runs see the same actions whatever the speed part does
    fall_actions = np.random.default_rng([args.seed, 1]).uniform(
        -1, 1, (args.fall_steps, args.fall_envs, size)).astype(np.float32)
    report["fall_envs"], report["fall_steps"], report["hold"] = (
        args.fall_envs, args.fall_steps, args.hold)
    report["falls"] = {name: {"fresh": _falls(f, o, fall_actions, 1, args.seed),
                              "held": _falls(f, o, fall_actions, args.hold, args.seed)}
                       for name, (f, o) in backends.items()}
    _print(report)
    if args.json:
        print(json.dumps(report))
    return 0


def _speed(backends: dict, actions: np.ndarray, repeats: int,
           seed: int) -> dict[str, object]:
    """Best-of-``repeats`` raw and env steps per CPU second of each backend, and ratios."""
    best: dict[str, dict[str, float]] = {name: {"raw": 0.0, "env": 0.0} for name in backends}
    for _ in range(repeats):
        for name, (factory, options) in backends.items():
            raw = factory.raw_steps_per_s(options, actions.shape[1], actions,
                                          time.process_time)
            env = _env_rate(factory, options, actions, seed)
            best[name]["raw"] = max(best[name]["raw"], raw)
            best[name]["env"] = max(best[name]["env"], env)
    out: dict[str, object] = {
        "cpu_steps_per_s": best,
        "ratio_env_to_raw": {n: b["env"] / b["raw"] for n, b in best.items()}}
    if len(best) == 2:
        out["ratio_mujoco_env_to_pybullet_env"] = best["mujoco"]["env"] / best["pybullet"]["env"]
        out["ratio_mujoco_raw_to_pybullet_raw"] = best["mujoco"]["raw"] / best["pybullet"]["raw"]
    return out


def _print(report: dict) -> None:
    """The report as a few readable lines."""
    best = report.get("cpu_steps_per_s")
    if best:
        print(f"{'':10} {'raw steps/cpu-s':>16} {'env steps/cpu-s':>16} {'env/raw':>8}")
        for name, b in best.items():
            print(f"{name:10} {b['raw']:16.0f} {b['env']:16.0f} {b['env'] / b['raw']:8.2f}")
    if "ratio_mujoco_env_to_pybullet_env" in report:
        print(f"mujoco / pybullet: env {report['ratio_mujoco_env_to_pybullet_env']:.2f} "
              f"(target >= 5), raw {report['ratio_mujoco_raw_to_pybullet_raw']:.2f}")
    print(f"fall rates: {report['fall_envs']} copies x {report['fall_steps']} steps")
    for name, f in report["falls"].items():
        fresh, held = f["fresh"], f["held"]
        print(f"{name:10} falls/min: fresh actions {fresh['falls_per_min']:.2f} "
              f"({fresh['falls']}), held {report['hold']} steps {held['falls_per_min']:.2f} "
              f"({held['falls']}); max object speed "
              f"{max(fresh['max_object_speed'], held['max_object_speed']):.2f} m/s")
        for kind, f in (("fresh", fresh), ("held", held)):
            print(f"{'':10} joint speeds at step ends, {kind}: wrist mean "
                  f"{f['mean_wrist_speed']:.2f} (max {f['max_wrist_speed']:.2f}), other "
                  f"joints mean {f['mean_finger_speed']:.2f} rad/s")


if __name__ == "__main__":
    sys.exit(main())
