"""How many goal orientations a box (or the egg) can match while lying flat on the palm.

A box resting on a face of a level palm can take any yaw but no tilt; pitching the palm
(the hand's wrist flexion, +-0.785 rad, docs/rh8d-facts) adds tilts about one horizontal
axis; a palm free to tilt about both horizontal axes (the "about xy" rows) can match every
goal. This hand's wrist adduction (``wrist_adduction``, the "about zy" rows) is not a roll:
its hinge turns the level palm about its normal (the world's vertical), so with flexion it
tips the palm sideways by at most asin(sin 0.785 sin 0.785) = 0.52 rad, and only while
pitched (wrist rotation, the roll about the wrist-to-fingertip axis, is fixed in the
paper and here). A goal farther than the success tolerance from every such pose can only be
reached with the object held off its face by the fingers. This script draws goals from a
task's goal families and prints, for each, the share within a few distances of the
nearest flat-on-the-palm pose, with a level palm and with the wrist's pitch.

The distance from an orientation ``q`` to the nearest pose with face ``f`` down on a palm
pitched by ``t`` about axis ``a`` is the angle between ``q``'s face normal ``q n_f`` and
the palm's down direction ``rot_a(t) (-z)`` (swing-twist: the yaw left over is free), so
the minimum runs over the six faces and a grid of pitches.

The egg (``--object egg``, a spheroid with its long axis along its own x) lies on its
side: its long axis in the palm's plane, its spin about that axis (it rolls) and its yaw
free. The distance to the nearest such pose is the angle between the long axis ``q x``
and the palm's plane, ``asin |q x . down|``, minimised over the same grid.

Usage:
    python examples/benchmarks/goal_geometry.py [--samples 200000] [--seed 0] [--object egg]

Prints the table, then the same figures as one JSON line. In the MuJoCo and PyBullet
scenes the wrist flexion axis is the world's -y (the hand's mount, rh8d.MOUNT_QUAT), so
the "about y" rows are this hand's.
"""

from __future__ import annotations

import argparse
import json

import torch

from lookahead_cli.task import quat
from lookahead_cli.task.inhand import sample_goal_family

#: wrist flexion's range (rad), docs/rh8d-facts.md (joint8: -0.7854 .. 0.7854)
WRIST_RANGE = 0.7854
DISTANCES = (0.1, 0.2, 0.3)
#: a box lying on a face (the cube, the parallelepiped) or the egg lying on its side
SHAPES = ("box", "egg")


def _palm_down(wrist_range: float, axis: str, pitches: int) -> torch.Tensor:
    """``[p, 3]``: the palm's down direction ``rot(-z)`` over a grid of wrist angles
    about ``axis``: ``"x"``, ``"y"``, ``"xy"`` (a roll about x after the pitch about y,
    both within the range: a palm that tilts freely about both horizontal axes) or
    ``"zy"`` (a turn about the vertical after the pitch: this hand with
    ``wrist_adduction`` actuated, whose adduction hinge comes before flexion in the chain
    and turns the level palm about its normal, the world's z)."""
    t = torch.linspace(-wrist_range, wrist_range, pitches if wrist_range > 0 else 1,
                       dtype=torch.float64)
    if axis in ("xy", "zy"):
        flex, add = (g.flatten() for g in torch.meshgrid(t, t, indexing="ij"))
    else:
        flex = t if axis == "y" else torch.zeros_like(t)
        add = t if axis == "x" else torch.zeros_like(t)
    if axis == "zy":  # rot_z(add) rot_y(flex) (-z) = (-sin f cos a, -sin f sin a, -cos f)
        return torch.stack([-torch.sin(flex) * torch.cos(add), -torch.sin(flex) * torch.sin(add),
                            -torch.cos(flex)], dim=1)
    # rot_x(add) rot_y(flex) (-z) = (-sin f, cos f sin a, -cos f cos a)
    return torch.stack([-torch.sin(flex), torch.cos(flex) * torch.sin(add),
                        -torch.cos(flex) * torch.cos(add)], dim=1)


def distance_to_flat(q: torch.Tensor, wrist_range: float, axis: str,
                     pitches: int = 181, chunk: int = 4096, shape: str = "box") -> torch.Tensor:
    """``[n]``: angle (rad) from each orientation ``q`` ``[n, 4]`` to the nearest pose
    with a face of the box (``shape="box"``) flat on a palm tilted by at most
    ``wrist_range`` about the world's horizontal ``axis`` (``"x"``, ``"y"``, ``"xy"`` for
    both, or ``"zy"`` for this hand's adduction and flexion; the grid is ``pitches`` a
    side, coarser for the two-angle ones), or with the egg (``shape="egg"``) lying on
    its side there."""
    if shape not in SHAPES:
        raise ValueError(f"shape must be one of {SHAPES}, got {shape!r}")
    q = q.to(torch.float64)
    down = _palm_down(wrist_range, axis, pitches if len(axis) == 1 else min(pitches, 41))
    eye = torch.eye(3, dtype=torch.float64)
    out = []
    for part in q.split(chunk):
        n = part.shape[0]
        if shape == "egg":  # the long axis in the palm's plane: asin |axis . down|
            long_axis = quat.rotate(part, eye[0].expand(n, 3))
            sin = (long_axis @ down.T).abs().clamp(max=1.0)
            out.append(torch.asin(sin.amin(dim=1)))
            continue
        normals = torch.stack([quat.rotate(part, eye[i].expand(n, 3)) for i in range(3)],
                              dim=1)
        faces = torch.cat([normals, -normals], dim=1)  # [n, 6, 3] outward face normals
        cos = torch.einsum("nfk,pk->nfp", faces, down).clamp(-1.0, 1.0)
        out.append(torch.acos(cos.amax(dim=(1, 2))))
    return torch.cat(out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=200_000, help="goals per family")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--object", choices=SHAPES, default="box",
                        help="a box on a face (the cube, the parallelepiped) or the egg on "
                             "its side")
    args = parser.parse_args(argv)
    if args.samples < 1:
        parser.error(f"--samples must be at least 1, got {args.samples}")
    pose = ("a face flat on the palm" if args.object == "box"
            else "the egg lying on its side on the palm")
    print(f"share of goals within d of a pose with {pose} ({args.samples} goals per family)")
    print(f"{'goals':<14} {'palm':<22} " + " ".join(f"d<={d:<5}" for d in DISTANCES)
          + "  mean (rad)")
    report = []
    for mode in ("any", "isaacgymenvs"):
        q = sample_goal_family(mode, args.samples, torch.Generator().manual_seed(args.seed))
        rows = [("level", 0.0, "x")] + [(f"pitch +-{WRIST_RANGE:.2f} about {a}",
                                         WRIST_RANGE, a) for a in ("x", "y", "xy", "zy")]
        for label, reach, axis in rows:
            d = distance_to_flat(q, reach, axis, shape=args.object)
            shares = " ".join(f"{float((d <= x).double().mean()):<8.3f}" for x in DISTANCES)
            print(f"{mode:<14} {label:<22} {shares} {float(d.mean()):.3f}")
            report.append({"goal_mode": mode, "wrist_range": reach, "axis": axis,
                           "mean": float(d.mean()),
                           "share_within": {str(x): float((d <= x).double().mean())
                                            for x in DISTANCES}})
    print(json.dumps({"samples": args.samples, "object": args.object, "rows": report}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
