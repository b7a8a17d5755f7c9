"""Batched quaternion maths in PyBullet's ``(x, y, z, w)`` order.

Every function works on tensors whose last dimension holds the quaternion (or the
3-vector) and broadcasts over the leading dimensions. Quaternions are unit Hamilton
quaternions; ``q`` and ``-q`` are the same rotation (the double cover), and the
distances below treat them as equal.

The conventions match PyBullet and IsaacGymEnvs: ``multiply(a, b)`` rotates by ``b``
first and then by ``a``; the rotation from ``b`` to ``a`` is ``multiply(a, conjugate(b))``.
"""

from __future__ import annotations

import math

import torch

__all__ = [
    "canonical",
    "conjugate",
    "difference",
    "from_axis_angle",
    "identity",
    "multiply",
    "normalize",
    "random_uniform",
    "rotate",
    "rotation_distance",
    "to_axis_angle",
    "wrap_angle",
]


def identity(n: int, device: torch.device | None = None,
             dtype: torch.dtype = torch.float32) -> torch.Tensor:
    """``n`` identity quaternions ``[n, 4]`` (``(0, 0, 0, 1)``)."""
    q = torch.zeros(n, 4, device=device, dtype=dtype)
    q[:, 3] = 1.0
    return q


def multiply(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Hamilton product ``a * b`` (apply ``b``, then ``a``).

    Args:
        a: ``[..., 4]`` quaternions ``(x, y, z, w)``.
        b: ``[..., 4]`` quaternions, broadcastable with ``a``.

    Returns:
        ``[..., 4]`` the product.
    """
    ax, ay, az, aw = a.unbind(-1)
    bx, by, bz, bw = b.unbind(-1)
    return torch.stack(
        (
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ),
        dim=-1,
    )


def conjugate(q: torch.Tensor) -> torch.Tensor:
    """The conjugate ``(-x, -y, -z, w)``: the inverse of a unit quaternion."""
    return torch.cat((-q[..., :3], q[..., 3:]), dim=-1)


def normalize(q: torch.Tensor, eps: float = 1e-12) -> torch.Tensor:
    """``q / |q|`` (a zero quaternion stays finite: its norm is floored at ``eps``)."""
    return q / q.norm(dim=-1, keepdim=True).clamp_min(eps)


def canonical(q: torch.Tensor) -> torch.Tensor:
    """The representative of ``{q, -q}`` with ``w >= 0``."""
    return torch.where(q[..., 3:] < 0, -q, q)


def rotate(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate vectors ``v`` ``[..., 3]`` by unit quaternions ``q`` ``[..., 4]``."""
    xyz = q[..., :3]
    w = q[..., 3:]
    t = 2.0 * torch.cross(xyz, v, dim=-1)
    return v + w * t + torch.cross(xyz, t, dim=-1)


def from_axis_angle(axis: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    """The rotation by ``angle`` (radians) about ``axis``.

    Args:
        axis: ``[..., 3]`` rotation axes (normalised here; a zero axis gives identity).
        angle: ``[...]`` angles in radians, broadcastable with ``axis[..., 0]``.

    Returns:
        ``[..., 4]`` unit quaternions.
    """
    axis = axis / axis.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    half = 0.5 * angle.unsqueeze(-1)
    return torch.cat((axis * torch.sin(half), torch.cos(half)), dim=-1)


def to_axis_angle(q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Axis and angle of unit quaternions, the angle in ``[0, pi]``.

    ``q`` and ``-q`` give the same result. Near the identity the axis is arbitrary
    (``(1, 0, 0)``) and the angle is 0.

    Returns:
        ``(axis [..., 3], angle [...])``.
    """
    q = canonical(normalize(q))
    xyz = q[..., :3]
    s = xyz.norm(dim=-1)
    angle = 2.0 * torch.atan2(s, q[..., 3])
    default = torch.zeros_like(xyz)
    default[..., 0] = 1.0
    small = (s < 1e-9).unsqueeze(-1)
    axis = torch.where(small, default, xyz / s.clamp_min(1e-12).unsqueeze(-1))
    return axis, angle


def difference(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """The rotation taking ``b`` to ``a``: ``a * conj(b)`` (IsaacGymEnvs' ``quat_diff``)."""
    return multiply(a, conjugate(b))


def rotation_distance(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Angle in radians, ``[0, pi]``, of the rotation between ``a`` and ``b``.

    ``2 * asin(clamp(|xyz of a * conj(b)|, max=1))`` as in IsaacGymEnvs' in-hand tasks;
    it depends on ``|xyz|`` only, so ``q`` and ``-q`` are at distance 0.
    """
    # xyz of a * conj(b), without forming w: b_w a_xyz - a_w b_xyz - a_xyz x b_xyz
    a_xyz, b_xyz = a[..., :3], b[..., :3]
    # (its negative, whose norm is the same, in three fused calls)
    xyz = torch.addcmul(torch.addcmul(torch.linalg.cross(a_xyz, b_xyz, dim=-1), a[..., 3:],
                                      b_xyz), b[..., 3:], a_xyz, value=-1.0)
    return torch.asin(torch.linalg.vector_norm(xyz, dim=-1).clamp(max=1.0)) * 2.0


def tilt_distance(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Angle in radians, ``[0, pi]``, between the directions that point down in the
    bodies of ``a`` and ``b``: their rotation distance ignoring any turn about the
    world's vertical axis (0 exactly when ``a = rot_z(d) * b`` for some ``d``).
    """
    a, b = torch.broadcast_tensors(a, b)
    down = torch.zeros((*a.shape[:-1], 3), dtype=a.dtype, device=a.device)
    down[..., 2] = -1.0
    da = rotate(conjugate(a), down)
    db = rotate(conjugate(b), down)
    sin = torch.linalg.vector_norm(torch.linalg.cross(da, db, dim=-1), dim=-1)
    return torch.atan2(sin, torch.linalg.vecdot(da, db))


def wrap_angle(angle: torch.Tensor) -> torch.Tensor:
    """Angles wrapped into ``(-pi, pi]``."""
    wrapped = torch.remainder(angle + math.pi, 2.0 * math.pi) - math.pi
    return torch.where(wrapped == -math.pi, torch.full_like(wrapped, math.pi), wrapped)


def random_uniform(
    n: int,
    generator: torch.Generator | None = None,
    device: torch.device | None = None,
    dtype: torch.dtype = torch.float32,
) -> torch.Tensor:
    """``n`` rotations drawn uniformly from SO(3) (Shoemake's method), ``[n, 4]``.

    Args:
        n: how many.
        generator: the random source (its device must match ``device``).
        device: where the result lives (default: the generator's device, else CPU).
        dtype: floating dtype of the result.
    """
    if device is None and generator is not None:
        device = generator.device
    u = torch.rand(n, 3, generator=generator, device=device, dtype=torch.float64)
    r1 = torch.sqrt(1.0 - u[:, 0])
    r2 = torch.sqrt(u[:, 0])
    t1 = 2.0 * math.pi * u[:, 1]
    t2 = 2.0 * math.pi * u[:, 2]
    q = torch.stack(
        (r1 * torch.sin(t1), r1 * torch.cos(t1), r2 * torch.sin(t2), r2 * torch.cos(t2)), dim=-1
    )
    return q.to(dtype)
