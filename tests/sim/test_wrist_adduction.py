"""``wrist_adduction: true``: the second wrist axis actuated as an 18th joint (both
backends), and the checks on the option."""

from __future__ import annotations

import numpy as np
import pytest
from lookahead_rh8d import rh8d
from lookahead_rh8d.options import HandOptions
from pydantic import ValidationError

from tests.fakes.hands import BACKENDS, make_hand_batch


def test_adduction_is_appended_after_the_papers_17_joints() -> None:
    assert rh8d.actuated_joints() == rh8d.ACTUATED_JOINTS
    wide = rh8d.actuated_joints(True)
    assert wide[:17] == rh8d.ACTUATED_JOINTS and wide[17] == "wrist_adduction"
    assert rh8d.held_joints() == ("wrist_rotation", "wrist_adduction")
    assert rh8d.held_joints(True) == ("wrist_rotation",)
    lower, upper = rh8d.joint_limits(wide)
    assert (lower[17], upper[17]) == (-0.7854, 0.7854)


def test_adduction_needs_full_actuation() -> None:
    with pytest.raises(ValidationError, match="wrist_adduction needs actuation: full"):
        HandOptions(wrist_adduction=True, actuation="under")


def _final_object_y(backend: str, adduction: float) -> float:
    """Object y after 2 s with the fingers open, the wrist level in flexion and
    adduction commanded to ``adduction`` (an action in [-1, 1])."""
    batch = make_hand_batch(backend, wrist_adduction=True, reset_joint_noise=0.0,
                            reset_position_noise=0.0, task={"goal_mode": "vertical"})
    batch.reset(seed=0)
    sl = batch.task.layout.slices()
    assert batch.task.action_size == 18 and sl["joint_pos"].stop - sl["joint_pos"].start == 18
    action = -np.ones((1, 18), dtype=np.float32)
    action[0, 0] = 0.0  # wrist flexion at 0 (mid-range)
    action[0, 17] = adduction
    for _ in range(120):
        out = batch.step(action)
    joint = float(out["state"][0, sl["joint_pos"]][17])
    y = float(out["state"][0, sl["object_pos"]][1])
    batch.close()
    assert joint == pytest.approx(adduction * 0.7854, abs=0.02)  # the servo holds it
    return y


@pytest.mark.parametrize("backend", BACKENDS)
def test_adduction_rolls_the_palm_about_the_wrist_to_fingertip_axis(backend: str) -> None:
    """The palm rolled toward the little finger (+y) carries the object that way, and
    toward the thumb (-y) the other way: the axis is horizontal along x, unlike
    flexion's (about y)."""
    level = _final_object_y(backend, 0.0)
    assert _final_object_y(backend, 1.0) - level > 0.01
    assert _final_object_y(backend, -1.0) - level < -0.01
