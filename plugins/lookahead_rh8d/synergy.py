"""Adaptive-synergy tendon law (Catalano et al. 2014), position input.

Each tendon ``t`` pulls the joints it drives with tension
``T_t = k_t * max(0, theta_t - sum_i R_i q_i)`` (a tendon cannot push), and each joint
feels ``tau_i = R_i T_t - K q_i``: the ``tau = R^T tau_M - K q`` of the paper's
under-actuated hand, with ``theta_t`` the motor's position command.

PyBullet applies explicit joint torques, which diverge with the stiff tendon on the
hand's light phalanges (~1e-6 kg m^2) at 240 Hz. So the law is realised through
PyBullet's implicit joint motors instead: each joint is driven toward the position where
its own synergy torque vanishes (the others held), with ``|tau_i|`` plus a small margin
as the motor's force limit. A free finger settles at the law's equilibrium without
ringing; a blocked joint pushes with ``tau_i`` (plus the margin), and the tension it
leaves unspent closes the other joints further (the adaptive behaviour).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


class AdaptiveSynergy:
    """The synergy law for a set of tendon-driven joints.

    Args:
        tendon_of_joint: for each driven joint, the index of its tendon.
        upper: upper limits (rad) of the driven joints (lower limits are 0).
        tendon_stiffness: ``k_t`` (N/m).
        joint_stiffness: ``K`` (N m/rad).
        moment_arm: ``R_i = moment_arm * upper_i`` (m).
        closure_margin: a full command closes a free finger this fraction past its limits.
        force_margin: added to each joint motor's force limit (N m): the authority the
            motor needs to damp the finger near equilibrium, where ``tau`` vanishes.
    """

    def __init__(
        self,
        tendon_of_joint: Sequence[int],
        upper: Sequence[float],
        tendon_stiffness: float,
        joint_stiffness: float,
        moment_arm: float,
        closure_margin: float,
        force_margin: float = 0.01,
    ) -> None:
        self.tendon = np.asarray(tendon_of_joint, dtype=np.int64)
        self.num_tendons = int(self.tendon.max()) + 1
        self.upper = np.asarray(upper, dtype=np.float64)
        self.kt = float(tendon_stiffness)
        self.k = float(joint_stiffness)
        self.r = moment_arm * self.upper
        self.force_margin = float(force_margin)
        # A free finger with tension T sits at q_i = R_i T / K = upper_i * (moment_arm T / K):
        # full closure (plus margin) needs T_full; the motor must then reach theta_max.
        t_full = (1.0 + closure_margin) * self.k / moment_arm
        sum_r_upper = np.bincount(self.tendon, weights=self.r * self.upper,
                                  minlength=self.num_tendons)
        self.theta_max = t_full / self.kt + (1.0 + closure_margin) * sum_r_upper
        self._diag = self.k + self.kt * self.r * self.r

    def motor_positions(self, command: np.ndarray) -> np.ndarray:
        """Tendon motor positions ``theta`` (m) of commands in ``[0, 1]`` per tendon."""
        return np.clip(command, 0.0, 1.0) * self.theta_max

    def tension(self, theta: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Tendon tensions ``T`` (N) for motor positions ``theta`` and joints ``q``."""
        pulled = np.bincount(self.tendon, weights=self.r * q, minlength=self.num_tendons)
        return self.kt * np.maximum(theta - pulled, 0.0)

    def torques(self, theta: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Joint torques ``tau = R^T T - K q`` (N m)."""
        return self.r * self.tension(theta, q)[self.tendon] - self.k * q

    def motor_commands(self, theta: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Targets and force limits of the joint motors that realise the law.

        Returns:
            ``(target, force)``: for each joint the position (clipped to ``[0, upper]``)
            where its synergy torque vanishes with the other joints held, and
            ``|tau| + force_margin``.
        """
        pulled = np.bincount(self.tendon, weights=self.r * q, minlength=self.num_tendons)
        slack = theta - pulled
        tension = self.kt * np.maximum(slack, 0.0)
        tau = self.r * tension[self.tendon] - self.k * q
        # Excluding joint i's own pull: s_i = theta - sum_{j != i} R_j q_j.
        own = slack[self.tendon] + self.r * q
        target = np.where(own > 0.0, self.r * self.kt * own / self._diag, 0.0)
        return np.clip(target, 0.0, self.upper), np.abs(tau) + self.force_margin

    def free_equilibrium(self, command: np.ndarray) -> np.ndarray:
        """Joint positions of free fingers at rest under ``command`` (clipped to limits)."""
        theta = self.motor_positions(command)
        sum_r2 = np.bincount(self.tendon, weights=self.r * self.r, minlength=self.num_tendons)
        tension = self.kt * theta / (1.0 + self.kt * sum_r2 / self.k)
        return np.clip(self.r * tension[self.tendon] / self.k, 0.0, self.upper)
