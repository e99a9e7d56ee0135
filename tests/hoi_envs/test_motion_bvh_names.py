"""BVH naming families: synthetic hierarchies in each convention import with the expected
joint map; partial maps are refused; joint map files; ground contact and quality figures."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hoi_envs.motion.importers.bvh_names import (
    CORE_JOINTS,
    detect_joint_map,
    load_joint_map,
    missing_core_joints,
    split_name,
)
from hoi_envs.motion.importers.bvh_retarget import import_bvh
from hoi_envs.motion.importers.common import ImportFormatError
from smplx_assets.humanoid.body import neutral_body
from smplx_assets.humanoid.skeleton import BODY_JOINTS, SMPLX_INDEX, SMPLX_PARENTS

SIDES = {"left": ("Left", "L", "l"), "right": ("Right", "R", "r")}


def _names(table: dict[str, str]) -> dict[str, str]:
    """SMPL-X joint -> BVH name, ``{Side}``/``{S}``/``{s}`` filled for both sides."""
    out = {}
    for joint, tpl in table.items():
        if joint.startswith("side_"):
            for side, (a, b, c) in SIDES.items():
                out[f"{side}_{joint[5:]}"] = tpl.format(Side=a, S=b, s=c)
        else:
            out[joint] = tpl
    return out


LIMBS = ("hip", "knee", "ankle", "foot", "collar", "shoulder", "elbow", "wrist")


def _family(center: dict[str, str], limbs: tuple[str, ...]) -> dict[str, str]:
    return _names({**center, **{f"side_{j}": t for j, t in zip(LIMBS, limbs)}})


FAMILIES = {
    "cgspeed": (
        _family({"pelvis": "Hips", "spine1": "LowerBack", "spine2": "Spine", "spine3": "Spine1",
                 "neck": "Neck", "head": "Head"},
                ("{Side}UpLeg", "{Side}Leg", "{Side}Foot", "{Side}ToeBase", "{Side}Shoulder",
                 "{Side}Arm", "{Side}ForeArm", "{Side}Hand")),
        {"{S}HipJoint": "side_hip"}, {"{Side}FingerBase": "side_wrist", "{S}Thumb": "side_wrist"},
    ),
    "mixamo": (
        _family({"pelvis": "mixamorig:Hips", "spine1": "mixamorig:Spine",
                 "spine2": "mixamorig:Spine1", "spine3": "mixamorig:Spine2",
                 "neck": "mixamorig:Neck", "head": "mixamorig:Head"},
                tuple(f"mixamorig:{t}" for t in ("{Side}UpLeg", "{Side}Leg", "{Side}Foot",
                      "{Side}ToeBase", "{Side}Shoulder", "{Side}Arm", "{Side}ForeArm",
                      "{Side}Hand"))),
        {}, {"mixamorig:HeadTop_End": "head", "mixamorig:{Side}HandIndex1": "side_wrist"},
    ),
    "3dsmax": (
        _family({"pelvis": "Hips", "spine1": "LowerBack", "spine2": "Spine", "spine3": "Spine1",
                 "neck": "Neck", "head": "Head"},
                ("{Side}Hip", "{Side}Knee", "{Side}Ankle", "{Side}Toe", "{Side}Collar",
                 "{Side}Shoulder", "{Side}Elbow", "{Side}Wrist")),
        {"{S}HipJoint": "side_hip"}, {},
    ),
    "biped": (
        _family({"pelvis": "Bip01_Pelvis", "spine1": "Bip01_Spine", "spine2": "Bip01_Spine1",
                 "spine3": "Bip01_Spine2", "neck": "Bip01_Neck", "head": "Bip01_Head"},
                ("Bip01_{S}_Thigh", "Bip01_{S}_Calf", "Bip01_{S}_Foot", "Bip01_{S}_Toe0",
                 "Bip01_{S}_Clavicle", "Bip01_{S}_UpperArm", "Bip01_{S}_Forearm",
                 "Bip01_{S}_Hand")),
        {"Bip01": "root"}, {"Bip01_{S}_Toe0Nub": "side_foot", "Bip01_HeadNub": "head"},
    ),
    "asf": (
        _family({"pelvis": "root", "spine1": "lowerback", "spine2": "upperback",
                 "spine3": "thorax", "neck": "lowerneck", "head": "head"},
                ("{s}femur", "{s}tibia", "{s}foot", "{s}toes", "{s}clavicle", "{s}humerus",
                 "{s}radius", "{s}wrist")),
        {"{s}hipjoint": "side_hip", "upperneck": "head"},
        {"{s}hand": "side_wrist", "{s}thumb": "side_wrist"},
    ),
    "rigify": (
        _family({"pelvis": "DEF-spine", "spine1": "DEF-spine.001", "spine2": "DEF-spine.002",
                 "spine3": "DEF-spine.003", "neck": "DEF-spine.004", "head": "DEF-spine.006"},
                ("DEF-thigh.{S}", "DEF-shin.{S}", "DEF-foot.{S}", "DEF-toe.{S}",
                 "DEF-shoulder.{S}", "DEF-upper_arm.{S}", "DEF-forearm.{S}", "DEF-hand.{S}")),
        {"DEF-spine.005": "head"}, {},
    ),
    "unreal": (
        _family({"pelvis": "pelvis", "spine1": "spine_01", "spine2": "spine_02",
                 "spine3": "spine_03", "neck": "neck_01", "head": "head"},
                ("thigh_{s}", "calf_{s}", "foot_{s}", "ball_{s}", "clavicle_{s}",
                 "upperarm_{s}", "lowerarm_{s}", "hand_{s}")),
        {"root": "root"}, {"upperarm_twist_01_{s}": "side_shoulder", "ik_foot_root": "root"},
    ),
    "rokoko": (
        _family({"pelvis": "Hips", "spine1": "Spine1", "spine2": "Spine2", "spine3": "Spine3",
                 "neck": "Neck", "head": "Head"},
                ("{Side}Thigh", "{Side}Shin", "{Side}Foot", "{Side}Toe", "{Side}Shoulder",
                 "{Side}Arm", "{Side}ForeArm", "{Side}Hand")),
        {}, {"{Side}ToeEnd": "side_foot"},
    ),
    "biovision": (
        _family({"pelvis": "Hips", "spine1": "Waist", "spine2": "Chest", "spine3": "UpperChest",
                 "neck": "Neck", "head": "Head"},
                ("{Side}UpLeg", "{Side}LowLeg", "{Side}Foot", "{Side}Toe", "{Side}Collar",
                 "{Side}UpArm", "{Side}LowArm", "{Side}Hand")),
        {}, {},
    ),
    "daz": (
        _family({"pelvis": "hip", "spine1": "abdomen", "spine2": "abdomen2", "spine3": "chest",
                 "neck": "neck", "head": "head"},
                ("{s}thigh", "{s}shin", "{s}foot", "{s}toe", "{s}collar", "{s}shoulder",
                 "{s}elbow", "{s}hand")),
        {"{s}buttock": "side_hip"}, {},
    ),
    # Elbow and wrist with names no family uses: found as the upper arm's (elbow's) child.
    "structural": (
        _family({"pelvis": "Hips", "spine1": "Spine", "spine2": "Chest", "spine3": "UpperChest",
                 "neck": "Neck", "head": "Head"},
                ("{Side}UpLeg", "{Side}Leg", "{Side}Foot", "{Side}ToeBase", "{Side}Clavicle",
                 "{Side}UpperArm", "{Side}Bone07", "{Side}Bone08")),
        {}, {},
    ),
}  # fmt: skip
"""family -> (SMPL-X joint -> BVH name, inserted joints, leaf joints); see :func:`bvh_text`."""


def _side_names(table: dict[str, str]) -> dict[str, str]:
    """Extra joint name templates -> filled names (side templates for both sides)."""
    out = {}
    for name, joint in table.items():
        if joint.startswith("side_"):
            for side, (a, b, c) in SIDES.items():
                out[name.format(Side=a, S=b, s=c)] = f"{side}_{joint[5:]}"
        else:
            out[name] = joint
    return out


def bvh_text(
    family: str,
    frames: list[dict[str, tuple[float, float, float]]] | None = None,
    *,
    z_up: bool = False,
    drop: tuple[str, ...] = (),
) -> str:
    """A BVH of the neutral body (cm) in a naming family.

    Inserted joints sit halfway between the given SMPL-X joint and its parent (``root``:
    a root on the ground below the pelvis); leaves hang 3 cm below their joint. ``frames``
    give ``Zrotation Xrotation Yrotation`` per SMPL-X joint and ``root_pos`` (cm).
    """
    names, inserts, leaves = FAMILIES[family]
    names = {j: n for j, n in names.items() if j not in drop}
    inserts, leaves = _side_names(inserts), _side_names(leaves)
    body = neutral_body()
    R = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]) if z_up else np.eye(3)  # y-up -> z-up
    pos = {j: 100.0 * R @ body.position(j) for j in BODY_JOINTS}
    nodes: list[tuple[str, str | None, np.ndarray, str | None]] = []  # name, parent, pos, joint
    top = next((n for n, j in inserts.items() if j == "root"), None)
    if top:
        nodes.append((top, None, pos["pelvis"] * np.array([1, 0, 1]) if not z_up
                      else pos["pelvis"] * np.array([1, 1, 0]), None))  # fmt: skip
    placed: dict[str, str] = {}
    for j in BODY_JOINTS:
        p = SMPLX_PARENTS[SMPLX_INDEX[j]]
        parent = BODY_JOINTS[p] if p >= 0 else None
        while parent is not None and parent not in names:
            q = SMPLX_PARENTS[SMPLX_INDEX[parent]]
            parent = BODY_JOINTS[q] if q >= 0 else None
        up = placed.get(parent) if parent else top
        for n, below in inserts.items():
            if below == j:
                mid = (pos[j] + pos[parent]) / 2
                nodes.append((n, up, mid, None))
                up = n
        if j in names:
            nodes.append((names[j], up, pos[j], j))
            placed[j] = names[j]
    for n, j in leaves.items():
        if j == "root":
            nodes.append((n, top, nodes[0][2] + np.array([5.0, 0, 0]), None))
        elif j in placed:
            nodes.append((n, placed[j], pos[j] - R @ np.array([0, 3.0, 0]), None))
    where = {n: p for n, _, p, _ in nodes}
    lines, order = ["HIERARCHY"], []

    def emit(name: str, parent: str | None, depth: int) -> None:
        pad = "  " * depth
        order.append(name)
        lines.append(f"{pad}{'ROOT' if parent is None else 'JOINT'} {name}")
        off = where[name] - (where[parent] if parent else 0.0)
        lines.extend([pad + "{", pad + "  OFFSET " + " ".join(f"{v:.6f}" for v in off)])
        ch = "Zrotation Xrotation Yrotation"
        lines.append(pad + ("  CHANNELS 6 Xposition Yposition Zposition " + ch if parent is None
                            else "  CHANNELS 3 " + ch))  # fmt: skip
        kids = [n for n, p, _, _ in nodes if p == name]
        for c in kids:
            emit(c, name, depth + 1)
        if not kids:
            lines.extend([pad + "  End Site", pad + "  {", pad + "    OFFSET 0 1 0", pad + "  }"])
        lines.append(pad + "}")

    emit(nodes[0][0], None, 0)
    joint_of = {n: j for n, _, _, j in nodes}
    frames = frames or [{}]
    lines += ["MOTION", f"Frames: {len(frames)}", "Frame Time: 0.0333333333"]
    for f in frames:
        vals: list[float] = []
        for n in order:
            if n == order[0]:
                vals += list(f.get("root_pos", where[n]))
            vals += list(f.get(joint_of[n] or "", (0.0, 0.0, 0.0)))
        lines.append(" ".join(f"{v:.6f}" for v in vals))
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_family_detected(tmp_path, family):
    text = bvh_text(family, z_up=family == "unreal")
    expected = {n: j for j, n in FAMILIES[family][0].items()}
    path = tmp_path / f"{family}.bvh"
    path.write_text(text)
    from hoi_envs.motion.importers.bvh import parse_bvh

    motion = parse_bvh(path)
    assert detect_joint_map(motion.names, motion.parents) == expected
    assert missing_core_joints(expected) == []


@pytest.mark.parametrize("family", ["cgspeed", "3dsmax", "asf", "unreal"])
def test_family_imports_at_rest(tmp_path, family):
    path = tmp_path / f"{family}.bvh"
    path.write_text(bvh_text(family, [{}, {}], z_up=family == "unreal"))
    res = import_bvh(path)
    q = res.quality
    assert q.joint_map == {n: j for j, n in FAMILIES[family][0].items()}
    assert q.scale == pytest.approx(0.01, rel=1e-6)  # cm
    assert max(q.bone_error_max_deg.values()) < 0.5  # the rest pose is SMPL-X's
    assert q.clipped_hinges == 0
    for j, v in res.clip.joint_rot.items():
        np.testing.assert_allclose(v, 0.0, atol=1e-6, err_msg=j)
    assert q.lowest_foot_m == pytest.approx(0.0, abs=1e-9)
    assert any("floor offset" in line for line in q.summary())


def test_ambiguous_shoulder_resolved_by_structure():
    # cgspeed: LeftShoulder's child is the upper arm -> collar; 3ds-Max: its parent is the
    # collar and its child the elbow -> shoulder.
    cg = FAMILIES["cgspeed"][0]
    mx = FAMILIES["3dsmax"][0]
    assert cg["left_collar"] == mx["left_shoulder"] == "LeftShoulder"


def test_split_name():
    assert split_name("LHipJoint")[:2] == ("left", "hipjoint")
    assert split_name("thigh.R")[:2] == ("right", "thigh")
    assert split_name("rradius")[:2] == ("right", "radius")
    assert split_name("lowerback")[:2] == ("", "lowerback")
    assert split_name("Bip01_R_UpperArm")[:2] == ("right", "upperarm")


def test_partial_map_refused(tmp_path):
    bad = {n: j for j, n in FAMILIES["cgspeed"][0].items() if j not in ("left_knee", "neck")}
    path = tmp_path / "partial.bvh"
    path.write_text(bvh_text("cgspeed"))
    with pytest.raises(ImportFormatError) as err:
        import_bvh(path, joint_map=bad)
    msg = str(err.value)
    assert "left_knee" in msg and "neck" in msg and str(path) in msg and "--joint-map" in msg


def test_unrecognised_names_refused(tmp_path):
    text = bvh_text("cgspeed").replace("LeftUpLeg", "Thing1").replace("LeftLeg", "Thing2")
    text = text.replace("LeftFoot", "Thing3").replace("LeftToeBase", "Thing4")
    path = tmp_path / "odd.bvh"
    path.write_text(text)
    with pytest.raises(ImportFormatError, match=r"\['left_hip', 'left_knee', 'left_ankle'\]"):
        import_bvh(path)


def test_joint_map_files(tmp_path):
    full = {n: j for j, n in FAMILIES["cgspeed"][0].items()}
    (tmp_path / "m.json").write_text(json.dumps(full))
    (tmp_path / "m.yaml").write_text("\n".join(f"'{k}': {v}" for k, v in full.items()))
    assert load_joint_map(tmp_path / "m.json") == full == load_joint_map(tmp_path / "m.yaml")
    (tmp_path / "bad.yaml").write_text("Hips: hips\n")
    with pytest.raises(ImportFormatError, match="unknown SMPL-X joints"):
        load_joint_map(tmp_path / "bad.yaml")
    (tmp_path / "list.json").write_text("[1, 2]")
    with pytest.raises(ImportFormatError, match="must be a mapping"):
        load_joint_map(tmp_path / "list.json")
    with pytest.raises(FileNotFoundError, match="directory"):
        load_joint_map(tmp_path)
    # A renamed skeleton imports with its map.
    text = bvh_text("cgspeed").replace("LeftUpLeg", "Thing1")
    path = tmp_path / "odd.bvh"
    path.write_text(text)
    full["Thing1"] = full.pop("LeftUpLeg")
    assert import_bvh(path, joint_map=full).quality.joint_map["Thing1"] == "left_hip"


def test_ground_from_the_feet(tmp_path):
    # Frame 2 lifts the body 20 cm (a jump); frame 3 dips it 5 cm (one bad frame). The
    # ground comes from the feet of the frames that stand, not from the minimum.
    stand = {"root_pos": (0.0, 100.0 * neutral_body().position("pelvis")[1], 0.0)}
    y = stand["root_pos"][1]
    frames = [stand] * 30 + [{"root_pos": (0.0, y + 20.0, 0.0)}] * 5
    frames += [{"root_pos": (0.0, y - 5.0, 0.0)}]
    path = tmp_path / "jump.bvh"
    path.write_text(bvh_text("cgspeed", frames))
    res = import_bvh(path, fps=30.0)
    q = res.quality
    assert q.lowest_foot_m == pytest.approx(-0.05, abs=2e-3)  # the bad frame only
    from hoi_envs.motion.importers.kinematics import NeutralKinematics

    kin = NeutralKinematics()
    _, low = kin.body_track(kin.qpos(res.clip), (), ("left_ankle", "left_foot", "right_ankle",
                                                     "right_foot"))  # fmt: skip
    assert np.median(low[:30]) == pytest.approx(0.0, abs=1e-6)


def test_clipping_and_bone_error_reported(tmp_path):
    # A knee bent backwards 40 deg: clipped at the hinge limit, the shin is off by ~40 deg.
    frames = [{}, {"left_knee": (0.0, -40.0, 0.0)}]
    path = tmp_path / "knee.bvh"
    path.write_text(bvh_text("cgspeed", frames))
    q = import_bvh(path, fps=30.0, align_ground=False).quality
    assert q.clipped_hinges >= 1 and q.clipped_max_rad > np.radians(20)
    assert q.bone_error_max_deg["left_knee"] > 20.0
    assert q.bone_error_max_deg["right_knee"] < 0.5


def test_core_joint_list():
    assert len(CORE_JOINTS) == 16 and "spine" in CORE_JOINTS
    assert missing_core_joints({"a": "spine2"}) == [j for j in CORE_JOINTS if j != "spine"]


def test_directory_is_a_clear_error(tmp_path):
    with pytest.raises(ImportFormatError, match="is a directory"):
        import_bvh(tmp_path)


def test_cli_import_info_export_render(tmp_path, capsys):
    from hoi_envs.motion.__main__ import main
    from hoi_envs.motion.export import load_smplx_npz

    bvh = tmp_path / "walk.bvh"
    frames = [{"left_knee": (0.0, 30.0 * k / 9, 0.0)} for k in range(10)]
    bvh.write_text(bvh_text("3dsmax", frames))
    out = tmp_path / "clips"
    assert main(["import", "bvh", str(bvh), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "LeftShoulder=left_shoulder" in text and "LeftCollar=left_collar" in text
    assert "floor offset removed" in text and "hinge values clipped" in text
    clip_file = out / "bvh_walk.npz"
    assert clip_file.is_file()
    assert main(["info", str(clip_file)]) == 0
    assert '"frames": 10' in capsys.readouterr().out
    assert main(["export", str(clip_file), str(tmp_path / "walk_smplx.npz")]) == 0
    rec = load_smplx_npz(tmp_path / "walk_smplx.npz")
    assert rec.n_frames == 10 and rec.body_pose.shape == (10, 21, 3)
    # The left knee (SMPL-X body joint 4 -> body_pose row 3) bends by 30 deg at the end.
    assert np.linalg.norm(rec.body_pose[-1, 3]) == pytest.approx(np.radians(30.0), abs=1e-3)
    assert main(["export", str(clip_file), str(tmp_path / "walk_smplx.npz")]) == 2  # exists
    assert "exists" in capsys.readouterr().err
    mp4 = tmp_path / "walk.mp4"
    assert main(["render", str(clip_file), str(mp4), "--width", "64", "--height", "48",
                 "--every", "5"]) == 0  # fmt: skip
    assert "2 frames" in capsys.readouterr().out
    import cv2

    cap = cv2.VideoCapture(str(mp4))
    assert [cap.read()[0] for _ in range(3)] == [True, True, False]  # frames 0 and 5
    assert (cap.get(cv2.CAP_PROP_FRAME_WIDTH), cap.get(cv2.CAP_PROP_FPS)) == (64, 6)
    assert main(["render", str(clip_file), str(mp4), "--every", "0"]) == 2
    assert "--every must be" in capsys.readouterr().err
    # Bad inputs: a directory as the BVH, a directory as the clip, a joint map missing joints.
    assert main(["import", "bvh", str(tmp_path), "--out", str(out)]) == 2
    assert "is a directory" in capsys.readouterr().err
    assert main(["info", str(out) + "/"]) == 2
    assert "is a directory" in capsys.readouterr().err
    (tmp_path / "map.yaml").write_text("Hips: pelvis\nLeftHip: left_hip\n")
    assert main(["import", "bvh", str(bvh), "--joint-map", str(tmp_path / "map.yaml"),
                 "--out", str(out)]) == 2  # fmt: skip
    assert "right_hip" in capsys.readouterr().err
