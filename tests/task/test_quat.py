"""Quaternion maths: known rotations, composition, double cover, wrap-around."""

from __future__ import annotations

import math

import pytest
import torch

from lookahead_cli.task import quat

X = torch.tensor([1.0, 0.0, 0.0], dtype=torch.float64)
Y = torch.tensor([0.0, 1.0, 0.0], dtype=torch.float64)
Z = torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)


def q_axis(axis: torch.Tensor, angle: float) -> torch.Tensor:
    return quat.from_axis_angle(axis, torch.tensor(angle, dtype=torch.float64))


def test_known_rotations_of_vectors() -> None:
    qz90 = q_axis(Z, math.pi / 2)
    torch.testing.assert_close(qz90, torch.tensor([0, 0, math.sqrt(0.5), math.sqrt(0.5)],
                                                  dtype=torch.float64))
    torch.testing.assert_close(quat.rotate(qz90, X), Y)
    torch.testing.assert_close(quat.rotate(q_axis(X, math.pi / 2), Y), Z)
    torch.testing.assert_close(quat.rotate(q_axis(Y, math.pi / 2), Z), X)
    torch.testing.assert_close(quat.rotate(q_axis(Z, math.pi), X), -X)


def test_matches_pybullet_order_and_product() -> None:
    import pybullet
    a = [0.1, -0.3, 0.5, 0.8]
    b = [-0.6, 0.2, 0.1, 0.7]
    a = [v / math.sqrt(sum(x * x for x in a)) for v in a]
    b = [v / math.sqrt(sum(x * x for x in b)) for v in b]
    _, expected = pybullet.multiplyTransforms([0, 0, 0], a, [0, 0, 0], b)
    got = quat.multiply(torch.tensor(a, dtype=torch.float64), torch.tensor(b, dtype=torch.float64))
    torch.testing.assert_close(got, torch.tensor(expected, dtype=torch.float64))
    q_euler = pybullet.getQuaternionFromEuler([0.0, 0.0, 0.7])
    torch.testing.assert_close(q_axis(Z, 0.7), torch.tensor(q_euler, dtype=torch.float64))


def test_composition_adds_angles_about_one_axis() -> None:
    a, b = 0.4, 1.1
    composed = quat.multiply(q_axis(Z, a), q_axis(Z, b))
    torch.testing.assert_close(composed, q_axis(Z, a + b))
    # a * b applies b first: rotate X by 90 deg about Z (-> Y), then 90 deg about X (-> Z).
    ab = quat.multiply(q_axis(X, math.pi / 2), q_axis(Z, math.pi / 2))
    torch.testing.assert_close(quat.rotate(ab, X), Z)
    # inverse
    q = quat.normalize(torch.randn(16, 4, dtype=torch.float64, generator=torch.Generator()
                                   .manual_seed(1)))
    ident = quat.multiply(q, quat.conjugate(q))
    torch.testing.assert_close(ident, quat.identity(16, dtype=torch.float64))


def test_rotate_agrees_with_composition() -> None:
    g = torch.Generator().manual_seed(3)
    a = quat.random_uniform(32, g, dtype=torch.float64)
    b = quat.random_uniform(32, g, dtype=torch.float64)
    v = torch.randn(32, 3, generator=g, dtype=torch.float64)
    torch.testing.assert_close(quat.rotate(quat.multiply(a, b), v),
                               quat.rotate(a, quat.rotate(b, v)))
    torch.testing.assert_close(quat.rotate(a, v).norm(dim=-1), v.norm(dim=-1))


def test_double_cover_distance_zero_and_axis_angle_same() -> None:
    g = torch.Generator().manual_seed(0)
    q = quat.random_uniform(64, g, dtype=torch.float64)
    d = quat.rotation_distance(q, -q)
    assert float(d.abs().max()) < 1e-6
    axis_p, angle_p = quat.to_axis_angle(q)
    axis_n, angle_n = quat.to_axis_angle(-q)
    torch.testing.assert_close(angle_p, angle_n)
    torch.testing.assert_close(axis_p, axis_n)
    assert bool(((angle_p >= 0) & (angle_p <= math.pi + 1e-9)).all())
    canon = quat.canonical(-q)
    assert bool((canon[:, 3] >= 0).all())


def test_rotation_distance_known_angles() -> None:
    base = q_axis(Y, 0.3)
    for angle in (0.0, 0.1, 1.0, 2.5, math.pi):
        other = quat.multiply(q_axis(X, angle), base)
        d = float(quat.rotation_distance(other, base))
        assert d == pytest.approx(angle, abs=1e-6)
    # 3*pi/2 about one axis is pi/2 the other way round.
    d = float(quat.rotation_distance(q_axis(Z, 1.5 * math.pi), quat.identity(1)[0].double()))
    assert d == pytest.approx(math.pi / 2, abs=1e-6)


def test_axis_angle_round_trip() -> None:
    axis = torch.tensor([[1.0, 2.0, -0.5]], dtype=torch.float64)
    angle = torch.tensor([2.0], dtype=torch.float64)
    ax, an = quat.to_axis_angle(quat.from_axis_angle(axis, angle))
    torch.testing.assert_close(an, angle)
    torch.testing.assert_close(ax, axis / axis.norm())
    ax0, an0 = quat.to_axis_angle(quat.identity(1, dtype=torch.float64))
    assert float(an0) == 0.0 and ax0.tolist() == [[1.0, 0.0, 0.0]]


def test_wrap_angle() -> None:
    a = torch.tensor([0.0, math.pi, -math.pi, 3 * math.pi, 2 * math.pi + 0.5, -2 * math.pi - 0.5,
                      7.0], dtype=torch.float64)
    w = quat.wrap_angle(a)
    expected = torch.tensor([0.0, math.pi, math.pi, math.pi, 0.5, -0.5, 7.0 - 2 * math.pi],
                            dtype=torch.float64)
    torch.testing.assert_close(w, expected)
    assert bool(((w > -math.pi) & (w <= math.pi)).all())


def test_random_uniform_is_unit_seeded_and_uniform() -> None:
    q1 = quat.random_uniform(20000, torch.Generator().manual_seed(5))
    q2 = quat.random_uniform(20000, torch.Generator().manual_seed(5))
    assert torch.equal(q1, q2)
    torch.testing.assert_close(q1.norm(dim=-1), torch.ones(20000))
    # Uniform rotations: the rotation angle has density (1 - cos t) / pi, mean pi/2 + 2/pi.
    _, angle = quat.to_axis_angle(q1.double())
    assert float(angle.mean()) == pytest.approx(math.pi / 2 + 2 / math.pi, abs=0.02)
    # Rotated unit vector is uniform on the sphere: mean ~ 0.
    v = quat.rotate(q1, torch.tensor([0.0, 0.0, 1.0]).expand(20000, 3))
    assert float(v.mean(dim=0).abs().max()) < 0.03


def test_tilt_distance_ignores_turns_about_the_vertical_and_measures_the_rest() -> None:
    gen = torch.Generator().manual_seed(11)
    q = quat.random_uniform(64, gen)
    z = torch.tensor([[0.0, 0.0, 1.0]]).expand(64, 3)
    yawed = quat.multiply(quat.from_axis_angle(z, torch.rand(64, generator=gen) * 6.0), q)
    assert float(quat.tilt_distance(yawed, q).max()) < 1e-3  # a world yaw costs nothing
    assert float(quat.rotation_distance(yawed, q).max()) > 1.0  # the full metric sees it
    # a turn about a world horizontal axis by d tilts the body's down direction by d
    heading = torch.rand(64, generator=gen) * 6.28
    axis = torch.stack([heading.cos(), heading.sin(), torch.zeros(64)], dim=1)
    angle = torch.rand(64, generator=gen) * 3.0
    tilted = quat.multiply(quat.from_axis_angle(axis, angle), q)
    torch.testing.assert_close(quat.tilt_distance(tilted, q), angle, atol=2e-4, rtol=0)
    # never more than the full rotation distance, symmetric, and q == -q
    other = quat.random_uniform(64, gen)
    assert bool((quat.tilt_distance(other, q) <= quat.rotation_distance(other, q) + 1e-4).all())
    torch.testing.assert_close(quat.tilt_distance(other, q), quat.tilt_distance(q, other))
    torch.testing.assert_close(quat.tilt_distance(-other, q), quat.tilt_distance(other, q))
