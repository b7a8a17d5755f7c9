"""Options of the MuJoCo simulator plugin (every field described)."""

from __future__ import annotations

from typing import Literal

from lookahead_rh8d.options import HandOptions
from pydantic import Field, model_validator


class MuJoCoOptions(HandOptions):
    """The hand, the object, the physics and the task of the ``mujoco`` simulator.

    The object, actuation, density, size, reset and task options mean what they mean
    for ``pybullet``; the physics and actuator options below are MuJoCo's own.
    """

    # ------------------------------------------------------------------ physics
    timestep: float = Field(
        1.0 / 240.0, gt=0, le=0.05, description="Physics substep (s); 1/240 s x 4 = 60 Hz "
        "control, as PyBullet. 1/120 s x 2 is faster and still stable with the default "
        "armature (docs/simulator.md).",
    )
    integrator: Literal["implicitfast", "implicit", "Euler", "RK4"] = Field(
        "implicitfast", description="MuJoCo integrator; implicitfast treats the actuators' "
        "damping implicitly, which the light phalanges need.",
    )
    solver: Literal["Newton", "CG", "PGS"] = Field(
        "Newton", description="Constraint solver."
    )
    solver_iterations: int = Field(
        50, ge=1, le=1000, description="Constraint-solver iterations per substep (Newton "
        "converges in a few; this is a cap).",
    )
    cone: Literal["pyramidal", "elliptic"] = Field(
        "elliptic", description="Friction cone model. Elliptic (Coulomb's cone) holds the "
        "object better: under random actions the cube falls about half as often as with "
        "the pyramidal cone, at no measured cost in speed (docs/simulator.md).",
    )
    impratio: float = Field(
        1.0, gt=0, description="Ratio of frictional to normal constraint impedance (>1 "
        "reduces slip with the elliptic cone).",
    )
    noslip_iterations: int = Field(
        0, ge=0, le=100, description="Iterations of MuJoCo's no-slip post-solver (0: off); it "
        "removes the soft contacts' creep at some cost.",
    )
    armature: float = Field(
        1e-4, ge=0, description="Rotor inertia (kg m^2) added to every hand joint. The "
        "distal phalanges weigh ~1e-6 kg m^2: without armature the servos diverge at "
        "1/120 s (issue 15), and at 1e-5 a tendon-closed finger chatters 0.05 rad against "
        "its limits at 1/240 s; 1e-4 settles it (and leaves the servos' step responses "
        "as they were, tests/mujoco/test_calibration.py).",
    )
    friction: float = Field(
        0.8, ge=0, description="Sliding friction between object and hand (the object's "
        "coefficient wins the contact); atan(0.8) = 39 deg, as PyBullet's product 0.8 x 1.",
    )
    torsional_friction: float = Field(
        0.005, ge=0, description="Torsional friction of the object's contacts (used with "
        "condim 4 or 6 only)."
    )
    condim: Literal[3, 4, 6] = Field(
        3, description="Contact dimensionality of the object: 3 sliding friction (as "
        "PyBullet's defaults, no spinning or rolling friction), 4 adds torsional, 6 rolling.",
    )
    contact_timeconst: float = Field(
        0.0084, gt=0, description="Time constant (s) of the object's contacts (MuJoCo's "
        "solref; raised to twice the timestep when smaller). MuJoCo's default 0.02 lets the "
        "cube sink ~0.5 mm into the palm and slip more; stiffer contacts drop it less often.",
    )
    limit_timeconst: float = Field(
        0.0084, gt=0, description="Time constant (s) of the joint limits (solref; at least "
        "twice the timestep): stiff enough that a tendon pulling a finger past full closure "
        "overshoots its limits by less than 0.03 rad.",
    )
    gravity_compensation: bool = Field(
        True, description="Cancel the hand links' own weight (MuJoCo's gravcomp), as "
        "PyBullet's constraint motors hold the hand rigidly: without it the wrist servo "
        "sags ~0.013 rad under the palm and fingers. The object always feels gravity.",
    )
    joint_damping_scale: float = Field(
        0.0, ge=0, description="Multiplier of the table's joint damping (facts file). MuJoCo "
        "integrates it implicitly, so it is stable, but 0 keeps the calibration of PyBullet, "
        "where the servos' velocity gain does all the damping.",
    )
    # ------------------------------------------------------------------ position servos
    position_kp: float = Field(
        10.0, gt=0, description="Stiffness (N m/rad) of the finger and thumb position "
        "servos; with the force limit and the 2 rad/s ramp it matches PyBullet's step "
        "responses (tests/mujoco/test_calibration.py).",
    )
    position_kv: float = Field(
        0.05, ge=0, description="Damping (N m s/rad) of the finger and thumb servos.",
    )
    wrist_kp: float = Field(
        200.0, gt=0, description="Stiffness (N m/rad) of the wrist flexion servo (it carries "
        "the palm and the fingers), and of wrist adduction's when it is actuated.",
    )
    wrist_kv: float = Field(
        4.0, ge=0, description="Damping (N m s/rad) of the wrist flexion servo (and of "
        "adduction's when actuated): about 2.6 "
        "times critical for the wrist's reflected inertia, so that the palm does not overshoot "
        "its ramp after each reversal (at 1.0, 0.65 of critical, MuJoCo dropped the cube 4x "
        "as often as PyBullet under fresh random actions; at 4.0 1.5x: docs/simulator.md, "
        "Fall rate). The wrist trails its ramp by kv / kp x 2 rad/s = 0.04 rad.",
    )
    servo_dampratio: float | None = Field(
        None, gt=0, description="When set, every servo's damping is this ratio of critical "
        "damping for its joint's reflected inertia at qpos0 (MuJoCo's dampratio), instead "
        "of position_kv and wrist_kv. 2.0 drops the cube about as often as wrist_kv 4, but "
        "the oracle's error grows past its test's bound (docs/simulator.md, Fall rate).",
    )
    velocity_feedforward: bool = Field(
        False, description="Feed the servo ramp's velocity forward: a second actuator on "
        "each servo joint with the servo's kv as gain, fed the ramp's velocity, so that the "
        "force is kp (s - q) + kv (ds/dt - dq/dt) instead of kp (s - q) - kv dq/dt, within "
        "the same force limit (on the joint's total). It removes the trail of kv / kp x "
        "ramp speed, but the force steps at each ramp reversal drop the cube more often, "
        "hence off (docs/simulator.md, Fall rate).",
    )
    # ------------------------------------------------------------------ tendons
    tendon_joint_damping: float = Field(
        0.02, ge=0, description="Linear damping (N m s/rad) of the tendon-driven joints "
        "(under actuation), which settles a free finger at the synergy law's equilibrium; "
        "with tendon_joint_quadratic_damping it stands in for PyBullet's 6 rad/s cap on "
        "these joints (0.03 alone, the earlier default, let a fresh command close a finger "
        "at ~20 rad/s: docs/simulator.md, Fall rate).",
    )
    tendon_joint_quadratic_damping: float = Field(
        0.004, ge=0, description="Quadratic damping (N m s^2/rad^2) of the tendon-driven "
        "joints, a force c2 v |v| on top of the linear tendon_joint_damping (MuJoCo 4's "
        "damping polynomial): it brakes the fast first steps of a fresh tendon command, as "
        "PyBullet's 6 rad/s cap does, and barely touches slow motion; it adds no state "
        "(docs/simulator.md, Fall rate).",
    )
    tendon_timeconst: float = Field(
        0.0, ge=0, description="When > 0, the tendon motors follow their commands through "
        "a first-order filter with this time constant (s; MuJoCo's filterexact dynamics), so "
        "a fresh command does not pull a finger shut within one step. 0: the motor is at its "
        "command at once. Off: as with tendon_ramp_time, the oracle cannot see the "
        "filter's state (docs/simulator.md, Fall rate).",
    )
    tendon_ramp_time: float = Field(
        0.0, ge=0, description="When > 0, each tendon motor ramps toward its command at no "
        "more than a full closure's travel in this many seconds (integrated-velocity "
        "dynamics, as the position servos' ramp), which bounds the tendon-driven joints' "
        "speed as PyBullet's tendon_max_joint_velocity does. 0: no ramp. At 0.2 s (with "
        "tendon_joint_damping 0.02, no quadratic damping) the fall rates match PyBullet's "
        "best, but the ramp's position is state the task's state lacks and the oracle's "
        "estimate of it misses its test's bound, hence off (docs/simulator.md, Fall rate).",
    )

    @model_validator(mode="after")
    def _one_tendon_drive(self) -> MuJoCoOptions:
        """A tendon motor is either filtered or ramped, not both."""
        if self.tendon_timeconst > 0 and self.tendon_ramp_time > 0:
            raise ValueError("set at most one of tendon_timeconst and tendon_ramp_time")
        return self
