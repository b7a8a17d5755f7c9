"""One PyBullet DIRECT client holding the RH8D hand (palm up) and one object.

The hand's base is placed so that the centre of the palm's surface is the world origin:
x runs from the wrist toward the fingertips, y toward the little finger, z up. Wrist
rotation and wrist adduction are fixed (or held at 0 by their motors, ``wrist:
locked``; with ``wrist_adduction`` that joint is actuated by position too, an 18th); the
other 17 joints are actuated, either each by position (``full``) or as the
real hand (``under``): wrist flexion and thumb abduction by position, the four tendons
through :class:`~lookahead_rh8d.synergy.AdaptiveSynergy`.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as pb
from lookahead_rh8d import rh8d
from lookahead_rh8d.actuation import TENDONS, UNDER_POSITION_JOINTS, build_task
from lookahead_rh8d.rh8d import GRAVITY, MOUNT_POSITION, MOUNT_QUAT
from lookahead_rh8d.synergy import AdaptiveSynergy

from .objects import ObjectAsset
from .options import PyBulletOptions

__all__ = ["GRAVITY", "MOUNT_POSITION", "MOUNT_QUAT", "HandSim", "PyBulletBuilder",
           "PyBulletPhysics"]

#: Where renders show the goal orientation: a copy of the object floating beside the hand.
GOAL_DISPLAY = (0.0, 0.085, 0.085)
#: What the render camera looks at.
CAMERA_TARGET = (0.02, 0.02, 0.035)
#: Where an object waits, out of every contact, while its contacts are cleared.
FAR_AWAY = (0.0, 0.0, 100.0)


@contextlib.contextmanager
def quiet_stdout() -> Iterator[None]:
    """Silence C-level prints on stdout (PyBullet's URDF loader talks when merging links)."""
    try:
        fd = os.dup(1)
    except OSError:  # pragma: no cover - no stdout
        yield
        return
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        os.dup2(fd, 1)
        os.close(fd)


class HandSim:
    """The hand and one object in their own PyBullet client.

    Args:
        options: the simulator options.
        hand_urdf: path of the RH8D URDF (its fixed-wrist variant is loaded from beside
            it when ``options.wrist`` is ``fixed``).
        asset: the cached object.
    """

    def __init__(self, options: PyBulletOptions, hand_urdf: Path, asset: ObjectAsset) -> None:
        o = options
        self.options = o
        self.asset = asset
        self.cid = cid = pb.connect(pb.DIRECT)
        pb.setGravity(0.0, 0.0, GRAVITY, physicsClientId=cid)
        pb.setPhysicsEngineParameter(
            fixedTimeStep=o.timestep, numSolverIterations=o.solver_iterations,
            numSubSteps=0, deterministicOverlappingPairs=1, physicsClientId=cid,
        )
        flags = pb.URDF_USE_INERTIA_FROM_FILE | pb.URDF_MERGE_FIXED_LINKS
        if o.wrist == "fixed" and not o.wrist_adduction:
            hand_urdf = rh8d.fixed_wrist_path(hand_urdf)  # else wrist rotation held by its motor
        with quiet_stdout():
            self.hand = pb.loadURDF(str(hand_urdf), MOUNT_POSITION, MOUNT_QUAT,
                                    useFixedBase=True, flags=flags, physicsClientId=cid)
        index = {pb.getJointInfo(self.hand, j, physicsClientId=cid)[1].decode(): j
                 for j in range(pb.getNumJoints(self.hand, physicsClientId=cid))}
        self.joints = [index[n] for n in o.actuated_joints]
        lower, upper = o.joint_limits
        self.lower = np.asarray(lower)
        self.upper = np.asarray(upper)
        self._setup_dynamics(index)
        self.targets = np.zeros(len(self.joints))  # the motors' targets (rad), last set
        self._setup_motors(index)
        self._load_object((0.0, 0.0, 0.1), (0.0, 0.0, 0.0, 1.0))
        self.spawn = np.array([0.0, 0.0, asset.half_height])
        self.goal_body: int | None = None
        self.angular = o.task.include_angular_velocity
        self.state_size = 2 * len(self.joints) + 10 + (3 if self.angular else 0)
        # where the state holds the servos' setpoints (task option include_setpoints):
        # PyBullet's position motors have no memory, so they are the targets last set
        layout = build_task(o).layout
        self._setpoints = layout.slice("servo_setpoint") if layout.has("servo_setpoint") \
            else None

    def _setup_dynamics(self, index: dict[str, int]) -> None:
        """Friction 1 on every hand link; URDF damping times ``joint_damping_scale``."""
        o, cid, hand = self.options, self.cid, self.hand
        damping = {j.name: j.damping for j in rh8d.JOINTS}
        for name, j in index.items():
            pb.changeDynamics(hand, j, lateralFriction=1.0,
                              jointDamping=o.joint_damping_scale * damping.get(name, 0.0),
                              physicsClientId=cid)
        pb.changeDynamics(hand, -1, lateralFriction=1.0, physicsClientId=cid)

    def _setup_motors(self, index: dict[str, int]) -> None:
        """Hold the fixed wrist joints; set the position and tendon motors' limits."""
        o, cid, hand = self.options, self.cid, self.hand
        fixed = [index[n] for n in rh8d.held_joints(o.wrist_adduction) if n in index]
        if fixed:
            pb.setJointMotorControlArray(
                hand, fixed, pb.POSITION_CONTROL, targetPositions=[0.0] * len(fixed),
                forces=[o.wrist_force] * len(fixed), physicsClientId=cid)
        self.under = o.actuation == "under"
        if self.under:
            self.pos_local = [rh8d.ACTUATED_JOINTS.index(n) for n in UNDER_POSITION_JOINTS]
            tendon_names = [n for t in TENDONS for n in t]
            self.tendon_joints = [index[n] for n in tendon_names]
            tendon_upper = self.upper[[rh8d.ACTUATED_JOINTS.index(n) for n in tendon_names]]
            self.synergy = AdaptiveSynergy(
                [t for t, names in enumerate(TENDONS) for _ in names], tendon_upper,
                o.tendon_stiffness, o.joint_stiffness, o.moment_arm, o.closure_margin,
                o.synergy_force_margin)
            self.theta = np.zeros(len(TENDONS))
            self._kp_t = [o.tendon_position_gain] * len(tendon_names)
            self._kd_t = [o.velocity_gain] * len(tendon_names)
        else:
            self.pos_local = list(range(len(self.joints)))
        self.pos_joints = [self.joints[i] for i in self.pos_local]
        lo, hi = self.lower[self.pos_local], self.upper[self.pos_local]
        self._mid, self._half = (lo + hi) / 2.0, (hi - lo) / 2.0
        wrist = {index[n] for n in rh8d.WRIST_SERVOS if n in index}
        self._forces = [o.wrist_force if self.joints[i] in wrist else o.finger_force
                        for i in self.pos_local]
        self._kp = [o.position_gain] * len(self.pos_joints)
        self._kd = [o.velocity_gain] * len(self.pos_joints)
        # A velocity limit set once per motor persists through the array calls later on.
        for j, force in zip(self.pos_joints, self._forces):
            pb.setJointMotorControl2(hand, j, pb.POSITION_CONTROL, targetPosition=0.0,
                                     force=force, maxVelocity=o.max_joint_velocity,
                                     physicsClientId=cid)
        for j in self.tendon_joints if self.under else []:
            pb.setJointMotorControl2(hand, j, pb.POSITION_CONTROL, targetPosition=0.0,
                                     force=0.0, maxVelocity=o.tendon_max_joint_velocity,
                                     physicsClientId=cid)

    def _load_object(self, pos, quat) -> None:
        o, cid = self.options, self.cid
        self.obj = pb.loadURDF(str(self.asset.urdf), pos, quat,
                               flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
        pb.changeDynamics(
            self.obj, -1, lateralFriction=o.friction, rollingFriction=o.rolling_friction,
            spinningFriction=o.spinning_friction, restitution=o.restitution,
            activationState=pb.ACTIVATION_STATE_DISABLE_SLEEPING, physicsClientId=cid)

    def _place_object(self, pos, quat) -> None:
        """Put the object at rest at ``pos``, ``quat``, forgetting its old contacts.

        The object is first moved far away and collision detection is run, which drops
        its contact manifolds (and their warm-start impulses): the next episode then
        does not depend on how the last one ended, so resets are exact.
        """
        cid = self.cid
        pb.resetBasePositionAndOrientation(self.obj, FAR_AWAY, (0.0, 0.0, 0.0, 1.0),
                                           physicsClientId=cid)
        pb.performCollisionDetection(physicsClientId=cid)
        pb.resetBasePositionAndOrientation(self.obj, pos, quat, physicsClientId=cid)
        pb.resetBaseVelocity(self.obj, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), physicsClientId=cid)

    # ------------------------------------------------------------------ control

    def apply(self, action: np.ndarray) -> None:
        """Set the motor targets of one control step (``action`` already in ``[-1, 1]``)."""
        npos = len(self.pos_joints)
        targets = self._mid + action[:npos] * self._half
        if self.under:
            self.theta = self.synergy.motor_positions((action[npos:] + 1.0) * 0.5)
        self.set_position_targets(targets)

    def set_position_targets(self, targets: np.ndarray) -> None:
        """Targets (rad) of the position-controlled joints, in their order."""
        self.targets = np.asarray(targets, dtype=np.float64).copy()
        pb.setJointMotorControlArray(
            self.hand, self.pos_joints, pb.POSITION_CONTROL, targetPositions=targets.tolist(),
            forces=self._forces, positionGains=self._kp, velocityGains=self._kd,
            physicsClientId=self.cid)

    def _tendon_motors(self) -> None:
        states = pb.getJointStates(self.hand, self.tendon_joints, physicsClientId=self.cid)
        q = np.array([s[0] for s in states])
        target, force = self.synergy.motor_commands(self.theta, q)
        pb.setJointMotorControlArray(
            self.hand, self.tendon_joints, pb.POSITION_CONTROL,
            targetPositions=target.tolist(), forces=force.tolist(),
            positionGains=self._kp_t, velocityGains=self._kd_t, physicsClientId=self.cid)

    def simulate(self) -> None:
        """Run the physics substeps of one control step."""
        cid = self.cid
        step = pb.stepSimulation
        if self.under:
            for _ in range(self.options.substeps):
                self._tendon_motors()
                step(physicsClientId=cid)
        else:
            for _ in range(self.options.substeps):
                step(physicsClientId=cid)

    # ------------------------------------------------------------------ state

    def read(self, out: np.ndarray) -> None:
        """Write the physical state (everything but ``prev_action``) into ``out``."""
        cid = self.cid
        states = pb.getJointStates(self.hand, self.joints, physicsClientId=cid)
        n = len(states)
        out[:n] = [s[0] for s in states]
        out[n:2 * n] = [s[1] for s in states]
        pos, orn = pb.getBasePositionAndOrientation(self.obj, physicsClientId=cid)
        lin, ang = pb.getBaseVelocity(self.obj, physicsClientId=cid)
        k = 2 * n
        out[k:k + 3] = pos
        out[k + 3:k + 7] = orn
        out[k + 7:k + 10] = lin
        if self.angular:
            out[k + 10:k + 13] = ang
        if self._setpoints is not None:
            out[self._setpoints] = self.targets

    def reset(self, joint_pos: np.ndarray, obj_pos: np.ndarray, obj_quat: np.ndarray) -> None:
        """Place the joints (at rest, motors holding them) and a new object (at rest)."""
        cid = self.cid
        for j, q in zip(self.joints, joint_pos.tolist()):
            pb.resetJointState(self.hand, j, q, 0.0, physicsClientId=cid)
        self.set_position_targets(joint_pos[self.pos_local])
        if self.under:
            self.theta = np.zeros(len(TENDONS))
        self._place_object(obj_pos.tolist(), obj_quat.tolist())

    def load_state(self, row: np.ndarray) -> None:
        """Set the client from one task-state ``row``: joint positions and velocities, the
        object's pose and linear velocity (angular velocity when the state holds it, else
        zero), with no contact left over (the object is moved away and collision
        detection run first, as at a reset). Motor targets are left to the next step's
        command."""
        cid, n = self.cid, len(self.joints)
        row = np.asarray(row, dtype=np.float64)
        for k, j in enumerate(self.joints):
            pb.resetJointState(self.hand, j, float(row[k]), float(row[n + k]),
                               physicsClientId=cid)
        base = 2 * n
        pos, quat, lin = row[base:base + 3], row[base + 3:base + 7], row[base + 7:base + 10]
        ang = row[base + 10:base + 13] if self.angular else np.zeros(3)
        pb.resetBasePositionAndOrientation(self.obj, FAR_AWAY, (0.0, 0.0, 0.0, 1.0),
                                           physicsClientId=cid)
        pb.performCollisionDetection(physicsClientId=cid)
        norm = float(np.linalg.norm(quat)) or 1.0
        pb.resetBasePositionAndOrientation(self.obj, pos.tolist(), (quat / norm).tolist(),
                                           physicsClientId=cid)
        pb.resetBaseVelocity(self.obj, lin.tolist(), ang.tolist(), physicsClientId=cid)

    def lowest_point(self, quat: np.ndarray) -> float:
        """How far below its centre the object reaches in orientation ``quat``."""
        rot = np.asarray(pb.getMatrixFromQuaternion(quat.tolist())).reshape(3, 3)
        return float(self.asset.support(rot[2]))

    def set_asset(self, asset: ObjectAsset) -> None:
        """Swap the object for ``asset``'s (out of the way until the next reset)."""
        cid = self.cid
        pb.removeBody(self.obj, physicsClientId=cid)
        if self.goal_body is not None:
            pb.removeBody(self.goal_body, physicsClientId=cid)
            self.goal_body = None
        self.asset = asset
        self._load_object(FAR_AWAY, (0.0, 0.0, 0.0, 1.0))

    # ------------------------------------------------------------------ render

    def render(self, width: int, height: int, goal: np.ndarray | None = None) -> np.ndarray:
        """An RGB frame of the scene by TinyRenderer; the goal shown beside the hand."""
        cid = self.cid
        if goal is not None:
            if self.goal_body is None:
                self.goal_body = pb.loadURDF(str(self.asset.goal_urdf), (0, 0, 0),
                                             useFixedBase=True, physicsClientId=cid)
            pb.resetBasePositionAndOrientation(self.goal_body, GOAL_DISPLAY, goal.tolist(),
                                               physicsClientId=cid)
        view = pb.computeViewMatrixFromYawPitchRoll(
            CAMERA_TARGET, 0.32, 45.0, -30.0, 0.0, 2, physicsClientId=cid)
        proj = pb.computeProjectionMatrixFOV(45.0, width / height, 0.01, 2.0,
                                             physicsClientId=cid)
        img = pb.getCameraImage(width, height, view, proj, renderer=pb.ER_TINY_RENDERER,
                                lightDirection=[0.4, -0.6, 1.0], shadow=1,
                                physicsClientId=cid)[2]
        return np.asarray(img, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()

    def close(self) -> None:
        """Disconnect the client."""
        with contextlib.suppress(pb.error):
            pb.disconnect(physicsClientId=self.cid)


class PyBulletPhysics:
    """``count`` :class:`HandSim` clients behind the shared
    :class:`~lookahead_rh8d.episodes.HandPhysics` protocol (one client per copy).

    Args:
        options: the simulator options.
        hand_urdf: the hand's URDF.
        asset: the cached object.
        count: clients to start.
    """

    def __init__(self, options: PyBulletOptions, hand_urdf: Path, asset: ObjectAsset,
                 count: int) -> None:
        self.sims = [HandSim(options, hand_urdf, asset) for _ in range(count)]
        sim = self.sims[0]
        self.lower, self.upper = sim.lower, sim.upper
        self.pos_local = np.asarray(sim.pos_local)
        self.spawn = sim.spawn
        self.asset = asset

    def step(self, rows: np.ndarray, action: np.ndarray, out: np.ndarray) -> None:
        """Apply, simulate and read each copy of ``rows`` in turn."""
        for j, i in enumerate(rows):
            sim = self.sims[i]
            sim.apply(action[j])
            sim.simulate()
            sim.read(out[j])

    def reset(self, i: int, joint_pos: np.ndarray, obj_pos: np.ndarray,
              obj_quat: np.ndarray) -> None:
        """See :meth:`HandSim.reset`."""
        self.sims[i].reset(joint_pos, obj_pos, obj_quat)

    def load_state(self, i: int, row: np.ndarray) -> None:
        """See :meth:`HandSim.load_state`."""
        self.sims[i].load_state(row)

    def read(self, i: int, out: np.ndarray) -> None:
        """See :meth:`HandSim.read`."""
        self.sims[i].read(out)

    def lowest_point(self, i: int, quat: np.ndarray) -> float:
        """See :meth:`HandSim.lowest_point`."""
        return self.sims[i].lowest_point(quat)

    def set_object(self, i: int, options: PyBulletOptions) -> None:
        """Give copy ``i`` the object of ``options`` (another density or rounding; its
        asset built once and cached on disk)."""
        from .objects import build

        self.sims[i].set_asset(build(options.object, options.density, options.size,
                                     rounding=options.rounding))

    def render(self, i: int, width: int, height: int, goal: np.ndarray) -> np.ndarray:
        """See :meth:`HandSim.render`."""
        return self.sims[i].render(width, height, goal)

    def close(self) -> None:
        """Disconnect every client."""
        for sim in self.sims:
            sim.close()
        self.sims = []


@dataclass(frozen=True)
class PyBulletBuilder:
    """Builds :class:`PyBulletPhysics` blocks (picklable, for worker processes).

    Attributes:
        options: the simulator options.
        hand_urdf: the hand's URDF.
        asset: the cached object.
    """

    options: PyBulletOptions
    hand_urdf: Path
    asset: ObjectAsset

    def __call__(self, count: int) -> PyBulletPhysics:
        """``count`` clients."""
        return PyBulletPhysics(self.options, self.hand_urdf, self.asset, count)
