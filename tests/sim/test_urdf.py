"""The generated RH8D URDF: committed file up to date, loads with the facts' joints."""

from __future__ import annotations

import pybullet as pb
import pytest
from lookahead_rh8d import rh8d

#: Joint limits as printed in shared/rh8d-facts.md (a second, independent copy).
FACT_LIMITS = {
    "wrist_rotation": (-1.5708, 1.5708), "wrist_adduction": (-0.7854, 0.7854),
    "wrist_flexion": (-0.7854, 0.7854), "thumb_abduction": (-0.6, 0.7854),
    "thumb_proximal": (0.0, 0.8), "thumb_middle": (0.0, 1.57), "thumb_distal": (0.0, 0.4),
    **{f"{f}_{p}": (0.0, 1.57) for f in ("index", "middle", "ring", "little")
       for p in ("proximal", "middle")},
    **{f"{f}_distal": (0.0, 1.0) for f in ("index", "middle", "ring", "little")},
}


def test_committed_urdf_equals_regenerated(tmp_path) -> None:
    committed = rh8d.repo_urdf_path()
    assert committed.is_file(), "urdf/rh8dr_right.urdf is missing: run python -m " \
        "lookahead_rh8d.rh8d --out urdf/rh8dr_right.urdf"
    out = tmp_path / "hand.urdf"
    assert rh8d.main(["--out", str(out)]) == 0
    assert out.read_text() == committed.read_text()
    assert rh8d.fixed_wrist_path(out).read_text() == \
        rh8d.fixed_wrist_path(committed).read_text()


def _load(path, flags=pb.URDF_USE_INERTIA_FROM_FILE):
    cid = pb.connect(pb.DIRECT)
    body = pb.loadURDF(str(path), useFixedBase=True, flags=flags, physicsClientId=cid)
    infos = [pb.getJointInfo(body, j, physicsClientId=cid)
             for j in range(pb.getNumJoints(body, physicsClientId=cid))]
    masses = {pb.getJointInfo(body, j, physicsClientId=cid)[12].decode():
              pb.getDynamicsInfo(body, j, physicsClientId=cid)[0] for j in range(len(infos))}
    pb.disconnect(physicsClientId=cid)
    return infos, masses


def test_pybullet_loads_19_revolute_joints_with_the_facts_limits() -> None:
    infos, masses = _load(rh8d.repo_urdf_path())
    revolute = {i[1].decode(): i for i in infos if i[2] == pb.JOINT_REVOLUTE}
    assert len(revolute) == 19
    assert set(revolute) == set(FACT_LIMITS)
    for name, (lo, hi) in FACT_LIMITS.items():
        info = revolute[name]
        assert (info[8], info[9]) == pytest.approx((lo, hi), abs=1e-9), name
        assert info[10] == pytest.approx(20.0) and info[11] == pytest.approx(2.0)
    assert revolute["wrist_flexion"][6] == pytest.approx(5.0)  # damping, facts
    assert revolute["index_distal"][6] == pytest.approx(0.001)
    assert masses["palm"] == pytest.approx(0.3) and masses["I_proximal"] == pytest.approx(0.046)
    assert masses["T_tip"] == pytest.approx(0.0135) and masses["T_pad"] == pytest.approx(0.0015)


def test_fixed_wrist_variant_keeps_the_17_actuated_joints() -> None:
    infos, _ = _load(rh8d.fixed_wrist_path(rh8d.repo_urdf_path()))
    revolute = [i[1].decode() for i in infos if i[2] == pb.JOINT_REVOLUTE]
    assert tuple(revolute) == rh8d.ACTUATED_JOINTS and len(revolute) == 17


def test_hand_urdf_is_regenerated_into_the_cache_when_the_repo_has_none(
        tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(rh8d, "repo_urdf_path", lambda: tmp_path / "absent" / rh8d.FILE_NAME)
    monkeypatch.setenv("LOOKAHEAD_CACHE", str(tmp_path / "cache"))
    path = rh8d.hand_urdf_path()
    assert path == tmp_path / "cache" / "urdf" / rh8d.FILE_NAME
    assert path.read_text() == rh8d.urdf_text()
    path.write_text("stale")
    assert rh8d.hand_urdf_path().read_text() == rh8d.urdf_text()
