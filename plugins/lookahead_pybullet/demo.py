"""Render a random-action episode to a GIF (and a still PNG) for the docs.

    python -m lookahead_pybullet.demo --gif docs/images/cube_random.gif \\
        --png docs/images/cube.png

Actions are uniform in ``[-1, 1]``, each held for ``--hold`` control steps so that the
fingers travel far enough to push the object (a new random action every 1/60 s mostly
cancels itself out at the joints' 2 rad/s).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np


def main(argv: list[str] | None = None) -> int:
    """Write the GIF and the PNG; prints their paths."""
    from lookahead_cli.video import write_video

    from .options import PyBulletOptions
    from .plugin import PyBulletSimulator

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--gif", type=Path, required=True, help="GIF to write.")
    parser.add_argument("--png", type=Path, help="Still frame to write (PNG).")
    parser.add_argument("--object", default="cube", help="cube, egg or parallelepiped.")
    parser.add_argument("--steps", type=int, default=240, help="Control steps (60 per s).")
    parser.add_argument("--every", type=int, default=2, help="Render every n-th step.")
    parser.add_argument("--hold", type=int, default=8, help="Steps each action is held.")
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--height", type=int, default=240)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--png-step", type=int, default=24,
                        help="Step whose frame is the PNG (rendered at twice the size).")
    args = parser.parse_args(argv)

    sim = PyBulletSimulator()
    env = sim.make_env(PyBulletOptions(object=args.object), 1, seed=args.seed)
    rng = np.random.default_rng(args.seed)
    frames = []
    still = None
    try:
        env.reset(seed=args.seed)
        frames.append(env.render(0, args.width, args.height))
        action = rng.uniform(-1, 1, (1, env.task.action_size)).astype(np.float32)
        for t in range(args.steps):
            if t % args.hold == 0:
                action = rng.uniform(-1, 1, action.shape).astype(np.float32)
            env.step(action)
            if t + 1 == args.png_step:
                still = env.render(0, 2 * args.width, 2 * args.height)
            if (t + 1) % args.every == 0:
                frames.append(env.render(0, args.width, args.height))
    finally:
        env.close()
    fps = 1.0 / (env.control_dt * args.every)
    print(write_video(frames, args.gif, fps=fps))
    if args.png is not None:
        import imageio.v2 as imageio

        from lookahead_cli.runs import atomic_path

        with atomic_path(args.png) as tmp:
            imageio.imwrite(tmp, still if still is not None else frames[-1], format="PNG")
        print(args.png)
    return 0


if __name__ == "__main__":
    sys.exit(main())
