"""``wrist_adduction: true``: the second wrist axis actuated as an 18th joint (both
backends), and the checks on the option."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from lookahead_rh8d import rh8d
from lookahead_rh8d.actuation import build_task
from lookahead_rh8d.options import HandOptions
from pydantic import ValidationError

from lookahead_cli.config import format_validation_error
from lookahead_cli.task import quat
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


def _settle(backend: str, adduction: float, span: float = 0.7854
            ) -> tuple[float, torch.Tensor, torch.Tensor]:
    """Object y and its orientation before and after 2 s with the fingers open, the wrist
    level in flexion and adduction commanded to ``adduction`` (an action in [-1, 1]) over
    targets +-``span``."""
    batch = make_hand_batch(backend, wrist_adduction=True, wrist_adduction_range=span,
                            reset_joint_noise=0.0, reset_position_noise=0.0,
                            task={"goal_mode": "vertical"})
    first_state, _goal = batch.reset(seed=0)
    sl = batch.task.layout.slices()
    assert batch.task.action_size == 18 and sl["joint_pos"].stop - sl["joint_pos"].start == 18
    action = -np.ones((1, 18), dtype=np.float32)
    action[0, 0] = 0.0  # wrist flexion at 0 (mid-range)
    action[0, 17] = adduction
    for _ in range(120):
        out = batch.step(action)
    joint = float(out["state"][0, sl["joint_pos"]][17])
    y = float(out["state"][0, sl["object_pos"]][1])
    before = torch.as_tensor(first_state[:, sl["object_quat"]], dtype=torch.float64)
    after = torch.as_tensor(out["state"][:, sl["object_quat"]], dtype=torch.float64)
    batch.close()
    assert joint == pytest.approx(adduction * span, abs=0.02)  # the servo holds it
    return y, before, after


def _final_object_y(backend: str, adduction: float, span: float = 0.7854) -> float:
    return _settle(backend, adduction, span)[0]


@pytest.mark.parametrize("backend", BACKENDS)
def test_adduction_swings_the_palm_toward_the_thumb_or_the_little_finger(backend: str) -> None:
    """Adduction one way carries the object toward the little finger (+y), the other way
    toward the thumb (-y)."""
    level = _final_object_y(backend, 0.0)
    assert _final_object_y(backend, 1.0) - level > 0.01
    assert _final_object_y(backend, -1.0) - level < -0.01


@pytest.mark.parametrize("backend", BACKENDS)
def test_adduction_turns_the_level_palm_about_its_normal_not_a_roll(backend: str) -> None:
    """The hinge comes before flexion in the chain with its axis normal to the palm: with
    flexion level it turns the palm (and the object on it) about the vertical, leaving the
    object's up direction where it was. A roll about the wrist-to-fingertip axis is wrist
    rotation's, fixed here as in the paper (docs/simulator.md)."""
    _y, before, after = _settle(backend, 1.0)
    assert float(quat.rotation_distance(after, before)[0]) > 0.3  # it turned ...
    assert float(quat.tilt_distance(after, before)[0]) < 0.1  # ... about the vertical


def test_adduction_range_needs_adduction_and_leaves_the_default_limits() -> None:
    with pytest.raises(ValidationError, match="wrist_adduction_range needs wrist_adduction") \
            as caught:
        HandOptions(wrist_adduction_range=0.3)
    # a model's own check reads as one line, without the whole options dict
    line = format_validation_error(caught.value, "sim.options")
    assert line.startswith("sim.options: ") and "{" not in line and "\n" not in line
    with pytest.raises(ValidationError):
        HandOptions(wrist_adduction=True, wrist_adduction_range=0.0)
    assert HandOptions().joint_limits == rh8d.joint_limits(rh8d.ACTUATED_JOINTS)
    wide = HandOptions(wrist_adduction=True)
    assert wide.joint_limits == rh8d.joint_limits(wide.actuated_joints)


def test_adduction_range_narrows_only_that_joints_targets() -> None:
    options = HandOptions(wrist_adduction=True, wrist_adduction_range=0.2)
    lower, upper = options.joint_limits
    full_lower, full_upper = rh8d.joint_limits(options.actuated_joints)
    assert (lower[17], upper[17]) == (-0.2, 0.2)
    assert (lower[:17], upper[:17]) == (full_lower[:17], full_upper[:17])
    targets = build_task(options).joint_targets(torch.tensor([[0.5] * 18]))[0]
    assert float(targets[17]) == pytest.approx(0.1)
    full_targets = build_task(HandOptions(wrist_adduction=True)).joint_targets(
        torch.tensor([[0.5] * 18]))[0]
    assert torch.equal(targets[:17], full_targets[:17])


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_narrowed_adduction_turns_the_palm_less(backend: str) -> None:
    """Full action over a 0.2 rad range: the servo holds the joint at 0.2 rad (checked
    in the helper) and the object slides less far than at the full 0.785 rad."""
    level = _final_object_y(backend, 0.0, span=0.2)
    small = _final_object_y(backend, 1.0, span=0.2) - level
    assert 0.0 <= small < _final_object_y(backend, 1.0) - level
