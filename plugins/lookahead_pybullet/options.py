"""Options of the PyBullet simulator plugin (every field described)."""

from __future__ import annotations

from typing import Literal

from lookahead_rh8d.options import HandOptions
from pydantic import Field


class PyBulletOptions(HandOptions):
    """The hand, the object, the physics and the task of the ``pybullet`` simulator."""

    wrist: Literal["fixed", "locked"] = Field(
        "fixed", description="How wrist rotation and adduction are held at 0 (paper): "
        "'fixed' loads the URDF variant where they are fixed joints (faster), 'locked' the "
        "19-joint URDF with the two joints held by their motors.",
    )
    # ------------------------------------------------------------------ physics
    timestep: float = Field(
        1.0 / 240.0, gt=0, le=0.05, description="Physics substep (s); PyBullet's default 1/240."
    )
    solver_iterations: int = Field(
        20, ge=1, le=500, description="Constraint-solver iterations per substep "
        "(PyBullet's default is 50; 20 keeps resting contacts steady at less cost).",
    )
    friction: float = Field(
        0.8, ge=0, description="Lateral friction between object and hand (the hand's "
        "coefficient is 1 and PyBullet multiplies the two); atan(0.8) = 39 deg.",
    )
    rolling_friction: float = Field(0.0, ge=0, description="Rolling friction of the object.")
    spinning_friction: float = Field(0.0, ge=0, description="Spinning friction of the object.")
    restitution: float = Field(0.0, ge=0, le=1, description="Restitution of the object.")
    joint_damping_scale: float = Field(
        0.0, ge=0, description="Multiplier of the URDF joint damping applied by PyBullet. "
        "PyBullet applies it explicitly and the facts' values (up to 5 N m s/rad on links of "
        "~1e-6 kg m^2) diverge at 1/240 s, so the default 0 damps through the motors instead.",
    )
    # ------------------------------------------------------------------ position control
    position_gain: float = Field(
        0.3, gt=0, le=1, description="PD position gain of PyBullet's POSITION_CONTROL "
        "(fraction of the position error corrected per substep).",
    )
    velocity_gain: float = Field(
        1.0, ge=0, le=1, description="PD velocity gain of PyBullet's POSITION_CONTROL."
    )
    # ------------------------------------------------------------------ tendons
    tendon_position_gain: float = Field(
        0.3, gt=0, le=1, description="Gain of the joint motors that realise the synergy law: "
        "each tendon joint is driven toward its synergy equilibrium with the synergy torque "
        "as force limit.",
    )
    synergy_force_margin: float = Field(
        0.01, ge=0, description="Added to each tendon joint motor's force limit |tau| (N m) "
        "so that the motor can damp the finger near equilibrium, where tau vanishes.",
    )
    tendon_max_joint_velocity: float = Field(
        6.0, gt=0, description="Velocity limit (rad/s) of tendon-driven joints (a free "
        "finger closes in ~0.3 s, facts).",
    )
