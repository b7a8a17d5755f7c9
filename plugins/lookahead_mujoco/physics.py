"""Copies of the MuJoCo scene behind the shared ``HandPhysics`` protocol.

One compiled ``MjModel`` serves every copy of a block; each copy is its own ``MjData``
(a copy given another object by a curriculum's schedule, :meth:`MuJoCoPhysics.set_object`,
steps a model compiled for that object, shared by the copies that hold it).
A control step computes every copy's controls in one numpy expression, then per copy
sets ``ctrl``, calls ``mj_step`` once for all substeps and copies ``qpos``/``qvel`` (and
the servo setpoints) into preallocated arrays; the state rows are then assembled for the
whole block at once. MuJoCo's quaternions are ``(w, x, y, z)``; the task's are
``(x, y, z, w)``: :func:`to_task_quat` and :func:`to_mujoco_quat` are the one place
that converts.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from lookahead_rh8d import rh8d
from lookahead_rh8d.actuation import TENDONS, build_task

from .options import MuJoCoOptions
from .scene import Scene, build_model, holding_motor_positions

#: Where renders show the goal orientation, and what the camera looks at (as PyBullet).
GOAL_DISPLAY = (0.0, 0.085, 0.085)
CAMERA_TARGET = (0.02, 0.02, 0.035)


def to_task_quat(wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo ``(..., [w, x, y, z])`` as the task's ``(..., [x, y, z, w])``."""
    return np.concatenate([wxyz[..., 1:4], wxyz[..., :1]], axis=-1)


def to_mujoco_quat(xyzw: np.ndarray) -> np.ndarray:
    """The task's ``(..., [x, y, z, w])`` as MuJoCo's ``(..., [w, x, y, z])``."""
    return np.concatenate([xyzw[..., 3:4], xyzw[..., :3]], axis=-1)


def rotation_matrix(xyzw: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion ``(x, y, z, w)``."""
    x, y, z, w = (float(v) for v in xyzw)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


class MuJoCoPhysics:
    """``count`` copies of one MuJoCo scene.

    Args:
        options: the simulator options.
        count: copies.
        scene: a compiled scene to share (built from ``options`` when ``None``).
    """

    def __init__(self, options: MuJoCoOptions, count: int, scene: Scene | None = None) -> None:
        self.options = o = options
        self.scene = scene or build_model(options)
        self.model = m = self.scene.model
        self.datas = [mujoco.MjData(m) for _ in range(count)]
        #: each copy's scene (all the same one, until set_object gives a copy another
        #: object; every scene has the same joints, bodies and state layout)
        self.scenes = [self.scene] * count
        self._scene_of: dict[tuple[float, float], Scene] = {self._key(o): self.scene}

        lower, upper = o.joint_limits
        self.lower, self.upper = np.asarray(lower), np.asarray(upper)
        self.pos_local = self.scene.servo_joints.copy()
        geo = self.scene.geometry
        self.spawn = np.array([0.0, 0.0, geo.half_height])
        self.angular = o.task.include_angular_velocity
        self._lo = self.lower[self.pos_local]
        self._hi = self.upper[self.pos_local]
        self._mid, self._half = (self._lo + self._hi) / 2.0, (self._hi - self._lo) / 2.0
        self._dt = o.control_dt
        self._vstep = o.max_joint_velocity * self._dt
        self._nservo = len(self.pos_local)
        self._nu = m.nu
        # per-copy mirrors of the servo setpoints (the actuators' act), updated each step
        self.setpoint = np.zeros((count, self._nservo))
        # and of the tendon motors' positions when they are actuator state
        self.motor = np.zeros((count, len(self.scene.tendon_act)))
        self.tendon_joints = np.array([rh8d.ACTUATED_JOINTS.index(n)
                                       for t in TENDONS for n in t], dtype=int)
        self._qpos = np.zeros((count, m.nq))
        self._qvel = np.zeros((count, m.nv))
        self._act = np.zeros((count, m.na))
        # each copy's ctrl, qpos, qvel and act arrays (views into its MjData, made once:
        # building them is a Python call per array and copy on every step otherwise)
        self._views = [(d.ctrl, d.qpos, d.qvel, d.act) for d in self.datas]
        self._renderer: mujoco.Renderer | None = None
        self._render_model: mujoco.MjModel | None = None
        self._substeps = o.substeps
        self._obj_body = self.model.body("object").id
        # where the state holds the servos' setpoints (task option include_setpoints)
        layout = build_task(o).layout
        self._setpoints = layout.slice("servo_setpoint") if layout.has("servo_setpoint") \
            else None

    # ------------------------------------------------------------------ control

    def controls(self, rows: np.ndarray, action: np.ndarray) -> np.ndarray:
        """``ctrl`` rows of one control step: each servo's setpoint velocity (the target
        reached within the step, at most ``max_joint_velocity``), under-actuated the
        tendon motor positions (with ``tendon_ramp_time`` their velocities, as the
        servos'), and with ``velocity_feedforward`` the servos' velocities
        again for their feed-forward actuators."""
        npos = self._nservo
        target = self._mid + action[:, :npos] * self._half
        delta = np.clip(target - self.setpoint[rows], -self._vstep, self._vstep)
        ctrl = np.empty((len(rows), self._nu))
        ctrl[:, :npos] = delta / self._dt
        syn = self.scene.synergy
        if syn is not None:
            theta = syn.motor_positions((action[:, npos:] + 1.0) * 0.5)
            rate = self.scene.tendon_rate
            if len(rate):  # ramped motors: the speed that reaches theta within the step
                theta = np.clip(theta - self.motor[rows], -rate * self._dt,
                                rate * self._dt) / self._dt
            ctrl[:, npos:npos + self.scene.num_tendons] = theta
        if len(self.scene.feedforward):
            ctrl[:, self.scene.feedforward] = ctrl[:, :npos]
        return ctrl

    def step(self, rows: np.ndarray, action: np.ndarray, out: np.ndarray) -> None:
        """One control step of copies ``rows``; their state rows into ``out``."""
        ctrl = self.controls(rows, np.asarray(action, dtype=np.float64))
        step, n, scenes = mujoco.mj_step, self._substeps, self.scenes
        qpos, qvel, acts, datas, views = self._qpos, self._qvel, self._act, self.datas, self._views
        # per copy only what cannot be batched: the controls in, the step, three row copies
        for j, i in enumerate(rows):
            c, qp, qv, ac = views[i]
            c[:] = ctrl[j]
            step(scenes[i].model, datas[i], n)
            qpos[i] = qp
            qvel[i] = qv
            acts[i] = ac
        stepped = acts[rows]
        self.setpoint[rows] = stepped[:, self.scene.servo_act]
        if len(self.scene.tendon_act):
            self.motor[rows] = stepped[:, self.scene.tendon_act]
        self._write(rows, out)

    # ------------------------------------------------------------------ state

    def _write(self, rows: np.ndarray, out: np.ndarray) -> None:
        sc = self.scene
        qpos, qvel = self._qpos[rows], self._qvel[rows]
        n = len(sc.qpos)
        out[:, :n] = qpos[:, sc.qpos]
        out[:, n:2 * n] = qvel[:, sc.dof]
        k, p, v = 2 * n, sc.obj_qpos, sc.obj_dof
        out[:, k:k + 3] = qpos[:, p:p + 3]
        out[:, k + 3:k + 7] = to_task_quat(qpos[:, p + 3:p + 7])
        out[:, k + 7:k + 10] = qvel[:, v:v + 3]
        if self.angular:
            # free-joint angular velocity is in the body frame; the state's in the world's
            for j, i in enumerate(rows):
                rot = self.datas[i].xmat[self._obj_body].reshape(3, 3)
                out[j, k + 10:k + 13] = rot @ qvel[j, v + 3:v + 6]
        if self._setpoints is not None:
            out[:, self._setpoints] = self.setpoint[rows]

    def read(self, i: int, out: np.ndarray) -> None:
        """Copy ``i``'s physical state into ``out`` (one state row)."""
        d = self.datas[i]
        self._qpos[i] = d.qpos
        self._qvel[i] = d.qvel
        self._write(np.array([i]), out[None, :])

    def reset(self, i: int, joint_pos: np.ndarray, obj_pos: np.ndarray,
              obj_quat: np.ndarray) -> None:
        """Copy ``i`` from scratch (``mj_resetData``: no warm start or contact carried
        over from the last episode): joints at rest at ``joint_pos`` with the servos'
        setpoints on them (and filtered or ramped tendon motors where they hold the
        fingers at rest), the object at rest at ``obj_pos``, ``obj_quat``."""
        sc, d = self.scenes[i], self.datas[i]
        m = sc.model
        mujoco.mj_resetData(m, d)
        d.qpos[sc.qpos] = joint_pos
        p = sc.obj_qpos
        d.qpos[p:p + 3] = obj_pos
        d.qpos[p + 3:p + 7] = to_mujoco_quat(np.asarray(obj_quat, dtype=np.float64))
        self.setpoint[i] = np.asarray(joint_pos)[self.pos_local]
        d.act[sc.servo_act] = self.setpoint[i]
        self.hold_tendons(i, joint_pos)
        mujoco.mj_forward(m, d)

    def load_state(self, i: int, row: np.ndarray) -> None:
        """Copy ``i`` from scratch at the physical state of one task-state ``row``: joint
        positions and velocities, the object's pose and velocities (its angular velocity
        zero when the state has none), no contact or warm start carried over. The
        servos' setpoints, which the state leaves out, are put where they hold each
        joint at its velocity (``kp (s - q) = kv qdot``, a servo tracking its ramp; ``s =
        q`` with the velocity feed-forward), the tendon motors where they hold the
        fingers at their positions and velocities. With ``include_setpoints`` the
        servos' setpoints are the state's ``servo_setpoint`` instead: the copy then
        steps exactly as the environment it was read from."""
        sc, d = self.scenes[i], self.datas[i]
        m = sc.model
        row = np.asarray(row, dtype=np.float64)
        n = len(sc.qpos)
        mujoco.mj_resetData(m, d)
        d.qpos[sc.qpos] = row[:n]
        d.qvel[sc.dof] = row[n:2 * n]
        base, p, v = 2 * n, sc.obj_qpos, sc.obj_dof
        quat = row[base + 3:base + 7]
        quat = quat / (float(np.linalg.norm(quat)) or 1.0)
        d.qpos[p:p + 3] = row[base:base + 3]
        d.qpos[p + 3:p + 7] = to_mujoco_quat(quat)
        d.qvel[v:v + 3] = row[base + 7:base + 10]
        if self.angular:  # the state's angular velocity is in the world frame
            d.qvel[v + 3:v + 6] = rotation_matrix(quat).T @ row[base + 10:base + 13]
        k = self.pos_local
        if self._setpoints is not None:  # the state holds them: exact
            self.setpoint[i] = np.clip(row[self._setpoints], self.lower[k], self.upper[k])
        else:  # guessed: where a servo tracking its ramp would be
            self.setpoint[i] = np.clip(row[:n][k] + sc.servo_lag * row[n:2 * n][k],
                                       self.lower[k], self.upper[k])
        d.act[sc.servo_act] = self.setpoint[i]
        self.hold_tendons(i, row[:n], row[n:2 * n])
        mujoco.mj_forward(m, d)

    def hold_tendons(self, i: int, joint_pos: np.ndarray,
                     joint_vel: np.ndarray | None = None) -> None:
        """Put copy ``i``'s tendon motors (when they are actuator state) where they hold
        free fingers at ``joint_pos`` (17 joints), at rest or moving at ``joint_vel``
        against the joints' damping (:func:`~.scene.holding_motor_positions`)."""
        sc = self.scene
        if not len(sc.tendon_act):
            return
        k = self.tendon_joints
        q = np.asarray(joint_pos, dtype=np.float64)[k]
        v = None if joint_vel is None else np.asarray(joint_vel, dtype=np.float64)[k]
        self.motor[i] = holding_motor_positions(sc.synergy, q, v,
                                                self.options.tendon_joint_damping)
        self.datas[i].act[sc.tendon_act] = self.motor[i]

    def lowest_point(self, i: int, quat: np.ndarray) -> float:
        """How far below its centre copy ``i``'s object reaches in orientation ``quat``."""
        return float(self.scenes[i].geometry.support(rotation_matrix(quat)[2]))

    @staticmethod
    def _key(options: MuJoCoOptions) -> tuple[float, float]:
        return (float(options.density), float(options.rounding))

    def set_object(self, i: int, options: MuJoCoOptions) -> None:
        """Give copy ``i`` the object of ``options`` (another density or rounding): the
        scene compiled for it (once per block, kept while a copy holds it) and fresh
        data, at rest until the next :meth:`reset` or :meth:`load_state`."""
        key = self._key(options)
        scene = self._scene_of.get(key)
        if scene is None:
            scene = self._scene_of[key] = build_model(options)
        self.scenes[i] = scene
        d = self.datas[i] = mujoco.MjData(scene.model)
        self._views[i] = (d.ctrl, d.qpos, d.qvel, d.act)
        held = {id(s) for s in self.scenes}
        self._scene_of = {k: s for k, s in self._scene_of.items() if id(s) in held}

    # ------------------------------------------------------------------ render

    def render(self, i: int, width: int, height: int, goal: np.ndarray) -> np.ndarray:
        """An RGB frame of copy ``i`` (MuJoCo's renderer; headless machines need
        ``MUJOCO_GL=egl``). The goal is drawn as a frame of axes beside the hand.

        Raises:
            RuntimeError: no OpenGL context could be made.
        """
        model = self.scenes[i].model
        if self._renderer is None or (self._renderer.width, self._renderer.height) != (
                width, height) or self._render_model is not model:
            if self._renderer is not None:
                self._renderer.close()
                self._renderer = self._render_model = None
            try:
                self._renderer = mujoco.Renderer(model, height, width)
                self._render_model = model
            except Exception as exc:
                raise RuntimeError(
                    f"MuJoCo cannot render here ({exc}); on a machine without a display "
                    "set MUJOCO_GL=egl (or osmesa) before starting") from None
        cam = mujoco.MjvCamera()
        cam.lookat[:] = CAMERA_TARGET
        cam.distance, cam.azimuth, cam.elevation = 0.32, 135.0, -30.0
        r = self._renderer
        r.update_scene(self.datas[i], camera=cam)
        rot = rotation_matrix(goal)
        scn = r.scene
        for axis in range(3):
            if scn.ngeom >= scn.maxgeom:
                break
            rgba = np.zeros(4, dtype=np.float32)
            rgba[axis], rgba[3] = 0.9, 1.0
            start = np.asarray(GOAL_DISPLAY, dtype=np.float64)
            mujoco.mjv_initGeom(scn.geoms[scn.ngeom], mujoco.mjtGeom.mjGEOM_CAPSULE,
                                np.zeros(3), np.zeros(3), np.zeros(9), rgba)
            mujoco.mjv_connector(scn.geoms[scn.ngeom], mujoco.mjtGeom.mjGEOM_CAPSULE, 0.003,
                                 start, start + 0.03 * rot[:, axis])
            scn.ngeom += 1
        return r.render().copy()

    def close(self) -> None:
        """Free the renderer (the data go with the object)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self.datas, self._views = [], []


@dataclass(frozen=True)
class MuJoCoBuilder:
    """Builds :class:`MuJoCoPhysics` blocks (picklable, for worker processes).

    Attributes:
        options: the simulator options.
    """

    options: MuJoCoOptions

    def __call__(self, count: int) -> MuJoCoPhysics:
        """``count`` copies of one compiled scene."""
        return MuJoCoPhysics(self.options, count)
