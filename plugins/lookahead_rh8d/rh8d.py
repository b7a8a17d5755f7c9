"""The Seed Robotics RH8D right hand as URDF, generated from a data table.

The table below restates ``shared/rh8d-facts.md``: 19 revolute joints at the published
origins, axes, limits and damping; the published link masses, inertias and centres of
mass; primitive collision shapes (boxes, capsules, cylinders) where the vendor uses
meshes. Each fingertip carries a small pressure-sensor pad on a fixed joint.

Regenerate the committed file with::

    python -m lookahead_rh8d.rh8d --out urdf/rh8dr_right.urdf
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, field
from pathlib import Path

#: Effort (N m) and velocity (rad/s) limits of every joint (facts file).
EFFORT = 20.0
VELOCITY = 2.0
HALF_PI = 1.5708

Vec3 = tuple[float, float, float]

#: Base orientation ``(x, y, z, w)`` that turns the palm up: forearm z -> world x,
#: forearm y -> world -z (both backends mount the hand so).
MOUNT_QUAT = (0.5, -0.5, 0.5, -0.5)
#: Where the palm's surface centre sits in the base frame of the mounted hand.
PALM_CENTRE_IN_BASE = (0.184 + 0.0375, 0.0, 0.015)
#: Base position that puts the palm's surface centre at the world origin.
MOUNT_POSITION = tuple(-v for v in PALM_CENTRE_IN_BASE)
#: Gravity along world z (m/s^2).
GRAVITY = -9.81


@dataclass(frozen=True)
class Joint:
    """One joint: name, parent and child links, origin in the parent, axis, limits."""

    name: str
    parent: str
    child: str
    xyz: Vec3
    rpy: Vec3
    axis: Vec3
    lower: float
    upper: float
    damping: float
    kind: str = "revolute"


@dataclass(frozen=True)
class Shape:
    """A primitive collision (and visual) shape in its link's frame.

    ``kind`` is ``box`` (``size`` = 3 edge lengths), ``capsule`` or ``cylinder``
    (``size`` = radius, length of the straight part; axis along the shape's z) or
    ``sphere`` (``size`` = radius).
    """

    kind: str
    size: tuple[float, ...]
    xyz: Vec3 = (0.0, 0.0, 0.0)
    rpy: Vec3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Link:
    """One link: mass, diagonal inertia at the centre of mass, shapes, colour name."""

    name: str
    mass: float
    inertia: Vec3
    com: Vec3
    shapes: tuple[Shape, ...] = field(default_factory=tuple)
    colour: str = "dark"


COLOURS: dict[str, tuple[float, float, float, float]] = {
    "dark": (0.16, 0.16, 0.18, 1.0),
    "grey": (0.55, 0.56, 0.58, 1.0),
    "light": (0.85, 0.85, 0.86, 1.0),
    "pad": (0.90, 0.45, 0.10, 1.0),
}

# --------------------------------------------------------------------------- joints

#: The 19 revolute joints (facts file, "Joints (19 revolute)").
JOINTS: tuple[Joint, ...] = (
    Joint("wrist_rotation", "world", "forearm", (0, 0, 0), (0, 0, 0), (0, 0, 1),
          -1.5708, 1.5708, 0.0),
    Joint("wrist_adduction", "forearm", "palm_axis", (0, 0, 0.184), (1.5708, 0, 0), (0, 0, 1),
          -0.7854, 0.7854, 5.0),
    Joint("wrist_flexion", "palm_axis", "palm", (0, 0, 0), (0, 1.5708, 0), (0, 0, 1),
          -0.7854, 0.7854, 5.0),
    Joint("thumb_abduction", "palm", "thumb_base", (-0.00834, 0.01579, 0.03795),
          (-2.5468, -0.6012, 0.3342), (0, 0, -1), -0.6, 0.7854, 0.3),
    Joint("thumb_proximal", "thumb_base", "T_proximal", (0, -0.01116, 0.00549),
          (1.5708, -1.0175, -1.5708), (0, 0, 1), 0.0, 0.8, 0.01),
    Joint("thumb_middle", "T_proximal", "T_middle", (0, -0.02159, 0), (0, 0, 0), (0, 0, 1),
          0.0, 1.57, 0.01),
    Joint("thumb_distal", "T_middle", "T_tip", (0, -0.02159, 0), (0, 0, 0.078), (0, 0, 1),
          0.0, 0.4, 0.001),
    Joint("index_proximal", "palm", "I_proximal", (-0.00430, 0.08129, 0.03679),
          (-0.0827, 0.1772, -2.9386), (0, 0, 1), 0.0, 1.57, 0.02),
    Joint("index_middle", "I_proximal", "I_middle", (0, -0.02587, 0), (0, 0, -0.015),
          (0, 0, 1), 0.0, 1.57, 0.01),
    Joint("index_distal", "I_middle", "I_tip", (0, -0.02587, 0), (0, 0, 0), (0, 0, 1),
          0.0, 1.0, 0.001),
    Joint("middle_proximal", "palm", "M_proximal", (-0.00120, 0.08290, 0.01183),
          (-0.02, 0.06, -2.9225), (0, 0, 1), 0.0, 1.57, 0.02),
    Joint("middle_middle", "M_proximal", "M_middle", (0, -0.02587, 0), (0, 0, -0.015),
          (0, 0, 1), 0.0, 1.57, 0.01),
    Joint("middle_distal", "M_middle", "M_tip", (0, -0.02587, 0), (0, 0, 0), (0, 0, 1),
          0.0, 1.0, 0.001),
    Joint("ring_proximal", "palm", "R_proximal", (-0.00112, 0.08187, -0.01303),
          (0.06, -0.04, -2.9292), (0, 0, 1), 0.0, 1.57, 0.02),
    Joint("ring_middle", "R_proximal", "R_middle", (0, -0.02587, 0), (0, 0, -0.015),
          (0, 0, 1), 0.0, 1.57, 0.01),
    Joint("ring_distal", "R_middle", "R_tip", (0, -0.02587, 0), (0, 0, 0), (0, 0, 1),
          0.0, 1.0, 0.001),
    Joint("little_proximal", "palm", "L_proximal", (-0.00317, 0.07314, -0.03763),
          (0.14, -0.17, -2.9516), (0, 0, 1), 0.0, 1.57, 0.02),
    Joint("little_middle", "L_proximal", "L_middle", (0, -0.02587, 0), (0, 0, -0.015),
          (0, 0, 1), 0.0, 1.57, 0.01),
    Joint("little_distal", "L_middle", "L_tip", (0, -0.02587, 0), (0, 0, 0), (0, 0, 1),
          0.0, 1.0, 0.001),
)

#: Joints held fixed in the paper's setup (palm yaw and roll).
FIXED_JOINTS: tuple[str, ...] = ("wrist_rotation", "wrist_adduction")
#: The 17 actuated joints, in state order.
ACTUATED_JOINTS: tuple[str, ...] = tuple(j.name for j in JOINTS if j.name not in FIXED_JOINTS)
#: The second wrist axis (palm roll), fixed by the paper, actuated on request.
WRIST_ADDUCTION = "wrist_adduction"
#: Joints driven with the wrist's servo gains and force limit (they carry the palm).
WRIST_SERVOS: tuple[str, ...] = ("wrist_flexion", WRIST_ADDUCTION)


def actuated_joints(wrist_adduction: bool = False) -> tuple[str, ...]:
    """The actuated joints in state order: the paper's 17, then wrist adduction when it
    is actuated too (appended last, so the first 17 keep their places)."""
    return ACTUATED_JOINTS + ((WRIST_ADDUCTION,) if wrist_adduction else ())


def held_joints(wrist_adduction: bool = False) -> tuple[str, ...]:
    """The wrist joints held at 0: both of :data:`FIXED_JOINTS`, or wrist rotation alone
    when adduction is actuated."""
    return tuple(n for n in FIXED_JOINTS if not (wrist_adduction and n == WRIST_ADDUCTION))
#: Prefix of each finger's links.
FINGERS: tuple[str, ...] = ("T", "I", "M", "R", "L")

# --------------------------------------------------------------------------- links


def _phalanx(radius: float, cyl_len: float, cyl_y: float, sphere_y: float) -> Shape:
    """The facts' cylinder (axis along y) + knuckle sphere, as one capsule.

    The capsule's straight part runs from the sphere centre to the far end of the
    cylinder, so it covers both shapes with one primitive.
    """
    far = cyl_y - cyl_len / 2.0
    length = sphere_y - far
    centre = (sphere_y + far) / 2.0
    return Shape("capsule", (radius, round(length, 6)), (0.0, round(centre, 6), 0.0),
                 (HALF_PI, 0.0, 0.0))


TIP = Shape("capsule", (0.008, 0.010), (0.0, -0.009, 0.0), (HALF_PI, 0.0, 0.0))
PAD = Shape("box", (0.002, 0.010, 0.010), (0.0075, -0.013, 0.0))
FINGER_PHALANX = _phalanx(0.008, 0.0162, -0.0115, -0.0036)
THUMB_PHALANX = _phalanx(0.0074, 0.011, -0.009, -0.004)
PAD_MASS = 0.0015


def _box_inertia(mass: float, size: Vec3) -> Vec3:
    a, b, c = size
    return (mass * (b * b + c * c) / 12.0, mass * (a * a + c * c) / 12.0,
            mass * (a * a + b * b) / 12.0)


def _links() -> tuple[Link, ...]:
    links = [
        Link("world", 0.0, (0.0, 0.0, 0.0), (0, 0, 0)),
        Link("forearm", 0.400, (9.54e-4, 9.54e-4, 2.40e-4), (0, 0, 0.079),
             (Shape("cylinder", (0.025, 0.16), (0.0, 0.0, 0.08)),), "grey"),
        Link("palm_axis", 0.100, (1.02e-5, 2.76e-5, 2.76e-5), (0, 0, 0)),
        Link("palm", 0.300, (3.11e-4, 2.32e-4, 1.01e-4), (0, 0.030, 0),
             (Shape("box", (0.03, 0.075, 0.09), (0.0, 0.0375, 0.0)),), "dark"),
        Link("thumb_base", 0.020, (2.06e-6, 2.06e-6, 9.6e-7), (0, 0, 0.0154)),
        Link("T_proximal", 0.0377, (2.03e-6, 1.03e-6, 2.03e-6), (0, -0.011, 0),
             (THUMB_PHALANX,), "dark"),
        Link("T_middle", 0.0377, (2.03e-6, 1.03e-6, 2.03e-6), (0, -0.011, 0),
             (THUMB_PHALANX,), "dark"),
    ]
    for f in FINGERS[1:]:
        links.append(Link(f"{f}_proximal", 0.0460, (3.03e-6, 1.27e-6, 3.03e-6),
                          (0, -0.0125, 0), (FINGER_PHALANX,), "dark"))
        links.append(Link(f"{f}_middle", 0.0260, (1.71e-6, 7.1e-7, 1.71e-6),
                          (0, -0.0125, 0), (FINGER_PHALANX,), "dark"))
    for f in FINGERS:
        links.append(Link(f"{f}_tip", 0.0135, (6.4e-7, 3.8e-7, 6.4e-7), (0, -0.010, 0),
                          (TIP,), "light"))
        links.append(Link(f"{f}_pad", PAD_MASS, _box_inertia(PAD_MASS, PAD.size), PAD.xyz,
                          (Shape("box", PAD.size, PAD.xyz),), "pad"))
    return tuple(links)


LINKS: tuple[Link, ...] = _links()


def _pad_joints() -> tuple[Joint, ...]:
    return tuple(
        Joint(f"{f}_pad_joint", f"{f}_tip", f"{f}_pad", (0, 0, 0), (0, 0, 0), (0, 0, 1),
              0.0, 0.0, 0.0, kind="fixed")
        for f in FINGERS
    )


# --------------------------------------------------------------------------- URDF text


def _num(v: float) -> str:
    text = f"{float(v):.6g}"
    return "0" if text in ("-0", "0") else text


def _vec(values: tuple[float, ...]) -> str:
    return " ".join(_num(v) for v in values)


def _geometry(shape: Shape) -> str:
    if shape.kind == "box":
        return f'<box size="{_vec(shape.size)}"/>'
    if shape.kind == "sphere":
        return f'<sphere radius="{_num(shape.size[0])}"/>'
    if shape.kind in ("capsule", "cylinder"):
        r, length = shape.size
        return f'<{shape.kind} radius="{_num(r)}" length="{_num(length)}"/>'
    raise ValueError(f"unknown shape kind {shape.kind!r}")


def _link_xml(link: Link) -> list[str]:
    out = [f'  <link name="{link.name}">']
    ixx, iyy, izz = link.inertia
    out += [
        "    <inertial>",
        f'      <origin xyz="{_vec(link.com)}" rpy="0 0 0"/>',
        f'      <mass value="{_num(link.mass)}"/>',
        f'      <inertia ixx="{_num(ixx)}" ixy="0" ixz="0" iyy="{_num(iyy)}" iyz="0" '
        f'izz="{_num(izz)}"/>',
        "    </inertial>",
    ]
    for shape in link.shapes:
        origin = f'<origin xyz="{_vec(shape.xyz)}" rpy="{_vec(shape.rpy)}"/>'
        out += [
            "    <visual>",
            f"      {origin}",
            f"      <geometry>{_geometry(shape)}</geometry>",
            f'      <material name="{link.colour}"/>',
            "    </visual>",
            "    <collision>",
            f"      {origin}",
            f"      <geometry>{_geometry(shape)}</geometry>",
            "    </collision>",
        ]
    out.append("  </link>")
    return out


def _joint_xml(joint: Joint) -> list[str]:
    out = [
        f'  <joint name="{joint.name}" type="{joint.kind}">',
        f'    <parent link="{joint.parent}"/>',
        f'    <child link="{joint.child}"/>',
        f'    <origin xyz="{_vec(joint.xyz)}" rpy="{_vec(joint.rpy)}"/>',
    ]
    if joint.kind == "revolute":
        out += [
            f'    <axis xyz="{_vec(joint.axis)}"/>',
            f'    <limit lower="{_num(joint.lower)}" upper="{_num(joint.upper)}" '
            f'effort="{_num(EFFORT)}" velocity="{_num(VELOCITY)}"/>',
            f'    <dynamics damping="{_num(joint.damping)}" friction="0"/>',
        ]
    out.append("  </joint>")
    return out


def urdf_text(fixed_wrist: bool = False) -> str:
    """The URDF of the RH8D right hand (deterministic: same table, same text).

    Args:
        fixed_wrist: make wrist rotation and wrist adduction fixed joints (the paper's
            setup with 17 revolute joints), which spares the simulator two joints and
            their motors.
    """
    lines = [
        '<?xml version="1.0"?>',
        "<!-- Seed Robotics RH8D right hand, generated by lookahead_rh8d.rh8d from the",
        "     facts in shared/rh8d-facts.md. Do not edit: regenerate with",
        "     python -m lookahead_rh8d.rh8d --out urdf/rh8dr_right.urdf",
    ]
    if fixed_wrist:
        lines.append("     Paper setup: wrist_rotation and wrist_adduction fixed at 0.")
    lines[-1] += " -->"
    lines.append('<robot name="rh8dr_right">')
    for name, rgba in COLOURS.items():
        lines.append(f'  <material name="{name}"><color rgba="{_vec(rgba)}"/></material>')
    for link in LINKS:
        lines += _link_xml(link)
    for joint in JOINTS + _pad_joints():
        if fixed_wrist and joint.name in FIXED_JOINTS:
            joint = Joint(joint.name, joint.parent, joint.child, joint.xyz, joint.rpy,
                          joint.axis, 0.0, 0.0, 0.0, kind="fixed")
        lines += _joint_xml(joint)
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def joint_limits(names: tuple[str, ...] = ACTUATED_JOINTS) -> tuple[list[float], list[float]]:
    """Lower and upper limits (rad) of the named joints, in that order."""
    by_name = {j.name: j for j in JOINTS}
    return [by_name[n].lower for n in names], [by_name[n].upper for n in names]


#: File names of the two generated variants.
FILE_NAME = "rh8dr_right.urdf"
FIXED_WRIST_FILE_NAME = "rh8dr_right_fixed_wrist.urdf"


def fixed_wrist_path(path: Path) -> Path:
    """Where the fixed-wrist variant goes beside the hand's URDF at ``path``."""
    return Path(path).with_name(FIXED_WRIST_FILE_NAME)


def write(path: Path) -> Path:
    """Write the URDF to ``path`` and the fixed-wrist variant beside it, atomically."""
    from lookahead_cli.runs import atomic_write_text

    atomic_write_text(Path(path), urdf_text())
    atomic_write_text(fixed_wrist_path(path), urdf_text(fixed_wrist=True))
    return Path(path)


def repo_urdf_path() -> Path:
    """The committed URDF: ``urdf/rh8dr_right.urdf`` at the repository root."""
    return Path(__file__).resolve().parents[2] / "urdf" / FILE_NAME


def hand_urdf_path() -> Path:
    """The hand's URDF to load: the committed file when present (with its fixed-wrist
    variant), else a copy generated into ``$LOOKAHEAD_CACHE/urdf`` (or
    ``~/.cache/lookahead/urdf``), regenerated whenever it differs from the table."""
    repo = repo_urdf_path()
    if repo.is_file() and fixed_wrist_path(repo).is_file():
        return repo
    from .objects import cache_root

    cached = cache_root() / "urdf" / FILE_NAME
    fresh = (
        cached.is_file()
        and fixed_wrist_path(cached).is_file()
        and cached.read_text() == urdf_text()
        and fixed_wrist_path(cached).read_text() == urdf_text(fixed_wrist=True)
    )
    if not fresh:
        write(cached)
    return cached


def main(argv: list[str] | None = None) -> int:
    """``python -m lookahead_rh8d.rh8d --out FILE``."""
    parser = argparse.ArgumentParser(
        description="Write the RH8D right-hand URDF (and its fixed-wrist variant beside it).")
    parser.add_argument("--out", type=Path, required=True, help="Where to write the URDF.")
    args = parser.parse_args(argv)
    write(args.out)
    print(args.out)
    print(fixed_wrist_path(args.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
