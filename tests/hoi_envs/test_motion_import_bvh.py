"""BVH parser and retargeting on small synthetic BVH texts (a 3-joint and a CMU-like one)."""

from __future__ import annotations

import numpy as np
import pytest

from hoi_envs.motion.importers.bvh import parse_bvh
from hoi_envs.motion.importers.bvh_retarget import import_bvh, retarget
from hoi_envs.motion.importers.common import ImportFormatError
from hoi_envs.util.rotations import axis_angle_to_matrix, quat_to_matrix, rot_x, rot_y, rot_z
from smplx_assets.humanoid.body import neutral_body
from smplx_assets.humanoid.mjcf import CANONICAL_TO_WORLD_QUAT
from smplx_assets.humanoid.skeleton import BODY_JOINTS, SMPLX_INDEX, SMPLX_PARENTS

THREE = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT LeftUpLeg
  {
    OFFSET 10 -5 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT LeftLeg
    {
      OFFSET 0 -40 0
      CHANNELS 3 Xrotation Yrotation Zrotation
      End Site
      {
        OFFSET 0 -40 0
      }
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.05
1 90 2 10 20 30 0 0 0 0 0 0
3 91 4 0 0 0 15 25 35 45 55 65
"""

_NAMES = {
    "pelvis": "Hips", "spine1": "Spine", "spine2": "Spine1", "spine3": "Spine2", "neck": "Neck",
    "head": "Head",
    **{f"{s}_{j}": f"{S}{n}" for s, S in (("left", "Left"), ("right", "Right")) for j, n in (
        ("hip", "UpLeg"), ("knee", "Leg"), ("ankle", "Foot"), ("foot", "ToeBase"),
        ("collar", "Shoulder"), ("shoulder", "Arm"), ("elbow", "ForeArm"), ("wrist", "Hand"))},
}  # fmt: skip
"""SMPL-X joint -> cgspeed/Mixamo BVH name."""


def _cmu_text(frames: list[dict[str, tuple[float, float, float]]], arms_down: bool = False) -> str:
    """A CMU-style BVH of the neutral body's 22 joints in cm (y up, facing +z)."""
    body = neutral_body()
    lines = ["HIERARCHY"]
    order: list[str] = []

    def offset(j: str) -> np.ndarray:
        p = SMPLX_PARENTS[SMPLX_INDEX[j]]
        o = body.position(j) - (body.position(BODY_JOINTS[p]) if p >= 0 else body.position(j))
        if arms_down and j.endswith(("_elbow", "_wrist")):
            o = np.array([0.0, -np.linalg.norm(o), 0.0])
        return 100.0 * o

    def emit(j: str, depth: int) -> None:
        pad = "  " * depth
        order.append(j)
        head = "ROOT" if j == "pelvis" else "JOINT"
        lines.append(f"{pad}{head} {_NAMES[j]}")
        lines.append(pad + "{")
        lines.append(pad + "  OFFSET " + " ".join(f"{v:.6f}" for v in offset(j)))
        ch = "Zrotation Xrotation Yrotation"
        lines.append(pad + ("  CHANNELS 6 Xposition Yposition Zposition " + ch if j == "pelvis"
                            else "  CHANNELS 3 " + ch))  # fmt: skip
        kids = [c for c in BODY_JOINTS if SMPLX_PARENTS[SMPLX_INDEX[c]] == SMPLX_INDEX[j]]
        for c in kids:
            emit(c, depth + 1)
        if not kids:
            lines.extend([pad + "  End Site", pad + "  {", pad + "    OFFSET 0 1 0", pad + "  }"])
        lines.append(pad + "}")

    emit("pelvis", 0)
    lines += ["MOTION", f"Frames: {len(frames)}", "Frame Time: 0.0333333333"]
    for f in frames:
        vals = []
        for j in order:
            if j == "pelvis":
                vals += list(f.get("root_pos", (0.0, 95.0, 0.0)))
            z, x, y = f.get(j, (0.0, 0.0, 0.0))
            vals += [z, x, y]
        lines.append(" ".join(f"{v:.6f}" for v in vals))
    return "\n".join(lines) + "\n"


def test_parse_channels_order_and_fk(tmp_path):
    path = tmp_path / "three.bvh"
    path.write_text(THREE)
    m = parse_bvh(path)
    assert [j.name for j in m.joints] == ["Hips", "LeftUpLeg", "LeftLeg"]
    assert m.joints[1].channels == ("Zrotation", "Xrotation", "Yrotation")
    assert m.frame_time == 0.05 and m.values.shape == (2, 12)
    np.testing.assert_allclose(m.root_positions(), [[1, 90, 2], [3, 91, 4]])
    G = m.global_rotations()
    d = np.radians
    np.testing.assert_allclose(G[0, 0], rot_z(d(10)) @ rot_y(d(20)) @ rot_x(d(30)), atol=1e-12)
    R1 = rot_z(d(15)) @ rot_x(d(25)) @ rot_y(d(35))
    R2 = rot_x(d(45)) @ rot_y(d(55)) @ rot_z(d(65))
    np.testing.assert_allclose(G[1, 2], R1 @ R2, atol=1e-12)
    np.testing.assert_allclose(m.rest_positions()[2], [10, -45, 0])


def test_cmu_rest_is_smplx_rest_and_rotations_transfer(tmp_path):
    path = tmp_path / "cmu.bvh"
    frames = [{}, {"left_elbow": (0.0, 0.0, 90.0), "root_pos": (100.0, 95.0, -50.0)}]
    path.write_text(_cmu_text(frames))
    clip = import_bvh(path, align_ground=False).clip
    assert clip.fps == 30.0 and "scale 0.01 m" in clip.source  # leg length: cm
    np.testing.assert_allclose(
        quat_to_matrix(clip.root_rot[0]), quat_to_matrix(CANONICAL_TO_WORLD_QUAT), atol=1e-9
    )
    for j, v in clip.joint_rot.items():
        np.testing.assert_allclose(v[0], 0.0, atol=1e-9, err_msg=j)
    # Frame 1 (t = 1/30 s): left elbow 90 deg about the (canonical = BVH) y axis.
    np.testing.assert_allclose(
        axis_angle_to_matrix(clip.joint_rot["left_elbow"][1]), rot_y(np.pi / 2), atol=1e-6
    )
    # BVH (x left, y up, z forward) cm -> world (x, -z, y) m.
    np.testing.assert_allclose(clip.root_pos[1], [1.0, 0.5, 0.95], atol=1e-6)


def test_rest_pose_difference_is_aligned(tmp_path):
    path = tmp_path / "down.bvh"
    path.write_text(_cmu_text([{}], arms_down=True))
    clip, _, _ = retarget(parse_bvh(path))
    body = neutral_body()
    bone = body.position("left_elbow") - body.position("left_shoulder")
    R = axis_angle_to_matrix(clip.joint_rot["left_shoulder"][0])
    np.testing.assert_allclose(R @ bone / np.linalg.norm(bone), [0.0, -1.0, 0.0], atol=1e-9)


@pytest.mark.parametrize(
    ("edit", "words"),
    [
        (lambda t: t.replace("MOTION", "MOTON"), "no MOTION section"),
        (
            lambda t: t.replace(
                "Zrotation Xrotation Yrotation", "Qrotation Xrotation Yrotation", 1
            ),
            "bad CHANNELS",
        ),
        (lambda t: t.replace("Frames: 2", "Frames: 3"), "'Frames' says 3 but 2"),
        (lambda t: t.replace("Frames: 2", "Frames: 0").rsplit("\n", 3)[0], "at least one frame"),
        (lambda t: t.replace("3 91 4", "3 nan 4"), "non-finite"),
        (lambda t: t.replace("45 55 65", "45 55"), "frame 1 has 11 values"),
        (
            lambda t: t.replace("OFFSET 0 -40 0\n      CHANNELS", "OFFSET 0 x 0\n      CHANNELS"),
            "must be a number",
        ),
        (lambda t: t.replace("JOINT LeftLeg", "JOINT LeftUpLeg"), "appears twice"),
    ],
)
def test_malformed_files_name_the_file(tmp_path, edit, words):
    path = tmp_path / "bad.bvh"
    path.write_text(edit(THREE))
    with pytest.raises(ImportFormatError) as err:
        parse_bvh(path)
    assert str(path) in str(err.value) and words in str(err.value)


def test_bad_joint_maps(tmp_path):
    path = tmp_path / "three.bvh"
    path.write_text(THREE)
    m = parse_bvh(path)
    with pytest.raises(ImportFormatError, match="unknown SMPL-X joints"):
        retarget(m, {"Hips": "pelvis", "LeftUpLeg": "left_thigh"})
    with pytest.raises(ImportFormatError, match="mapped from two BVH joints"):
        retarget(m, {"Hips": "left_hip", "LeftUpLeg": "left_hip"})
    # A 3-joint skeleton lacks the core joints: refused, not written as a rigid clip.
    with pytest.raises(ImportFormatError, match=r"core SMPL-X joints \['spine', 'right_hip'"):
        retarget(m, {"Hips": "pelvis", "LeftUpLeg": "left_hip", "LeftLeg": "left_knee"})
