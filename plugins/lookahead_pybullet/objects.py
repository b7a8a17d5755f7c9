"""The manipulated objects: cube, egg and parallelepiped, built with trimesh.

Mass and inertia come from trimesh (density times the mesh's volume and its moment of
inertia), never typed in. Each object is written once into a cache directory as an OBJ
mesh plus two URDFs (the dynamic object, and a visual-only copy that shows the goal in
renders); every environment then loads the cached files.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lookahead_cli.runs import atomic_write_text

#: Nominal density, kg/m^3 (IsaacGymEnvs in-hand tasks: ``object_asset_options.density = 500``).
NOMINAL_DENSITY = 500.0
#: Cube side (m): the facts file suggests 0.04-0.05 m for the RH8D's ~0.08 m palm.
CUBE_SIDE = 0.045
#: Egg semi-axes (m): 6 cm long, 4.5 cm across, lying along x.
EGG_SEMI_AXES = (0.030, 0.0225, 0.0225)
#: Icosphere subdivisions of the egg's convex mesh (162 vertices).
EGG_SUBDIVISIONS = 2
#: Bump when the files written change, so that old caches are not reused.
ASSET_VERSION = 1

_FACE_COLOURS = (
    (0.85, 0.20, 0.20), (0.20, 0.65, 0.25), (0.20, 0.40, 0.85),
    (0.95, 0.80, 0.15), (0.60, 0.25, 0.75), (0.95, 0.55, 0.15),
)


def cache_root() -> Path:
    """``$LOOKAHEAD_CACHE`` or ``~/.cache/lookahead``."""
    env = os.environ.get("LOOKAHEAD_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "lookahead"


@dataclass(frozen=True)
class ObjectAsset:
    """A cached object: files, physical properties and resting geometry.

    Attributes:
        name: ``cube``, ``egg`` or ``parallelepiped``.
        urdf: the dynamic object's URDF.
        goal_urdf: a visual-only copy (no collision, no mass) for renders.
        mass: kg, density times the mesh volume.
        inertia: principal moments (kg m^2) about the centre of mass.
        half_height: half the object's extent along z when it rests in its identity
            orientation (the resting height of its centre above the palm).
        radius: the largest distance from the centre to the surface.
        half_extents: half the box's sides, or the ellipsoid's semi-axes (m).
    """

    name: str
    urdf: Path
    goal_urdf: Path
    mass: float
    inertia: tuple[float, float, float]
    half_height: float
    radius: float
    half_extents: tuple[float, float, float]

    def support(self, direction: np.ndarray) -> float:
        """How far the object reaches from its centre along a unit ``direction``
        given in the object's frame."""
        d = np.asarray(direction, dtype=float)
        h = np.asarray(self.half_extents)
        if self.name == "egg":
            return float(np.sqrt(((d * h) ** 2).sum()))
        return float((np.abs(d) * h).sum())


def resting_half_height(name: str, size: float = 1.0) -> float:
    """Height (m) of the object's centre above the palm when it rests in its identity
    orientation (all three objects are ``CUBE_SIDE`` tall)."""
    if name not in ("cube", "egg", "parallelepiped"):
        raise ValueError(f"unknown object {name!r}")
    return CUBE_SIDE * size / 2.0


def _mesh(name: str, size: float):
    import trimesh

    if name == "cube":
        return trimesh.creation.box(extents=[CUBE_SIDE * size] * 3)
    if name == "parallelepiped":
        return trimesh.creation.box(extents=[2 * CUBE_SIDE * size, CUBE_SIDE * size,
                                             CUBE_SIDE * size])
    if name == "egg":
        mesh = trimesh.creation.icosphere(subdivisions=EGG_SUBDIVISIONS)
        mesh.apply_scale([a * size for a in EGG_SEMI_AXES])
        return mesh
    raise ValueError(f"unknown object {name!r}")


def _num(v: float) -> str:
    return f"{float(v):.9g}"


def _box_visuals(extents: np.ndarray) -> list[str]:
    """A body box plus one coloured tile per face, so that renders show orientation."""
    out = [_visual(f'<box size="{" ".join(_num(e) for e in extents)}"/>', (0, 0, 0),
                   (0.92, 0.92, 0.90))]
    half = extents / 2.0
    tile = 0.7 * extents
    thin = 0.002
    for axis in range(3):
        for sign in (1, -1):
            size = tile.copy()
            size[axis] = thin
            xyz = [0.0, 0.0, 0.0]
            xyz[axis] = sign * (half[axis] + thin / 2 - 0.0005)
            colour = _FACE_COLOURS[2 * axis + (0 if sign > 0 else 1)]
            out.append(_visual(f'<box size="{" ".join(_num(e) for e in size)}"/>', xyz, colour))
    return out


def _egg_visuals(mesh_file: str, semi: tuple[float, float, float]) -> list[str]:
    out = [_visual(f'<mesh filename="{mesh_file}"/>', (0, 0, 0), (0.95, 0.92, 0.80))]
    for axis in range(3):
        for sign in (1, -1):
            xyz = [0.0, 0.0, 0.0]
            xyz[axis] = sign * semi[axis] * 0.97
            colour = _FACE_COLOURS[2 * axis + (0 if sign > 0 else 1)]
            out.append(_visual(f'<sphere radius="{_num(0.2 * min(semi))}"/>', xyz, colour))
    return out


def _visual(geometry: str, xyz, rgb) -> str:
    return (
        f'    <visual><origin xyz="{" ".join(_num(v) for v in xyz)}" rpy="0 0 0"/>'
        f"<geometry>{geometry}</geometry>"
        f'<material name="m{_num(rgb[0])}_{_num(rgb[1])}_{_num(rgb[2])}">'
        f'<color rgba="{_num(rgb[0])} {_num(rgb[1])} {_num(rgb[2])} 1"/></material></visual>'
    )


def _urdf(name: str, visuals: list[str], collision: str | None, mass: float,
          inertia: np.ndarray) -> str:
    lines = ['<?xml version="1.0"?>', f'<robot name="{name}">', '  <link name="base">']
    lines += [
        "    <inertial>",
        '      <origin xyz="0 0 0" rpy="0 0 0"/>',
        f'      <mass value="{_num(mass)}"/>',
        f'      <inertia ixx="{_num(inertia[0])}" ixy="0" ixz="0" iyy="{_num(inertia[1])}" '
        f'iyz="0" izz="{_num(inertia[2])}"/>',
        "    </inertial>",
    ]
    lines += visuals
    if collision is not None:
        lines.append(f'    <collision><origin xyz="0 0 0" rpy="0 0 0"/>'
                     f"<geometry>{collision}</geometry></collision>")
    lines += ["  </link>", "</robot>", ""]
    return "\n".join(lines)


def build(name: str, density: float = 1.0, size: float = 1.0,
          root: Path | None = None) -> ObjectAsset:
    """The cached asset of an object, writing it on first use.

    Args:
        name: ``cube``, ``egg`` or ``parallelepiped``.
        density: multiplier of :data:`NOMINAL_DENSITY`.
        size: multiplier of the nominal dimensions.
        root: cache root (default :func:`cache_root`).
    """
    mesh = _mesh(name, size)
    mesh.density = NOMINAL_DENSITY * density
    mass = float(mesh.mass)
    tensor = np.asarray(mesh.moment_inertia, dtype=float)
    inertia = np.diag(tensor)
    if not np.allclose(tensor, np.diag(inertia), atol=1e-12 + 1e-6 * inertia.max()):
        raise ValueError(f"{name}: inertia is not diagonal in the mesh frame")
    extents = mesh.extents
    key = json.dumps({"v": ASSET_VERSION, "name": name, "density": density, "size": size},
                     sort_keys=True)
    digest = hashlib.sha256(key.encode()).hexdigest()[:12]
    folder = (root or cache_root()) / "objects" / f"{name}-{digest}"
    urdf = folder / "object.urdf"
    goal_urdf = folder / "goal.urdf"
    if name == "egg":
        semi = tuple(float(a) * size for a in EGG_SEMI_AXES)
        visuals = _egg_visuals("object.obj", semi)
        collision = '<mesh filename="object.obj"/>'
    else:
        visuals = _box_visuals(np.asarray(extents, dtype=float))
        collision = f'<box size="{" ".join(_num(e) for e in extents)}"/>'
    if not (urdf.is_file() and goal_urdf.is_file()):
        folder.mkdir(parents=True, exist_ok=True)
        if name == "egg":
            atomic_write_text(folder / "object.obj", mesh.export(file_type="obj"))
        atomic_write_text(urdf, _urdf(name, visuals, collision, mass, inertia))
        atomic_write_text(goal_urdf, _urdf(f"{name}_goal", visuals, None, 0.0, np.zeros(3)))
    radius = float(np.linalg.norm(mesh.vertices, axis=1).max())
    return ObjectAsset(name, urdf, goal_urdf, mass, tuple(float(v) for v in inertia),
                       float(extents[2]) / 2.0, radius,
                       tuple(float(e) / 2.0 for e in extents))
