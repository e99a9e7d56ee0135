"""BVH joint names -> SMPL-X joints: the common naming families, resolved by structure.

:func:`detect_joint_map` recognises, without configuration:

============================  =================================================================
family                        examples (left side; right alike)
============================  =================================================================
cgspeed / Mixamo              ``LeftUpLeg LeftLeg LeftFoot LeftToeBase LeftShoulder LeftArm
                              LeftForeArm LeftHand`` (optional ``mixamorig:`` prefix)
3ds-Max / CMU conversions     ``LHipJoint LeftHip LeftKnee LeftAnkle LeftToe LowerBack Spine
                              LeftCollar LeftShoulder LeftElbow LeftWrist``; biped
                              ``Bip01_L_Thigh Bip01_L_Calf Bip01_L_Clavicle Bip01_L_UpperArm``
ASF-derived (CMU AMC)         ``lhipjoint lfemur ltibia lfoot ltoes lclavicle lhumerus lradius
                              lwrist lhand lowerback upperback thorax lowerneck``
Blender / Rigify              ``thigh.L shin.L foot.L toe.L shoulder.L upper_arm.L forearm.L
                              hand.L`` (optional ``DEF-`` / ``ORG-`` prefix)
Unreal                        ``pelvis spine_01 thigh_l calf_l foot_l ball_l clavicle_l
                              upperarm_l lowerarm_l hand_l neck_01 head``
Rokoko                        ``LeftThigh LeftShin LeftFoot LeftToe Spine1..4 LeftShoulder
                              LeftArm LeftForeArm LeftHand``
============================  =================================================================

**Names.** A name is cut into lower-case words (namespace ``xxx:`` and ``DEF-``/``ORG-``/
``Bip01`` prefixes dropped; camel case, ``_ . - space`` and digits split), the side taken
from a ``left``/``l``/``right``/``r`` word or an ASF ``l``/``r`` prefix, and the rest
matched against :data:`LIMB_WORDS`. Helper bones (``twist``, ``roll``, ``end``, ``nub``,
``ik``, ``pole``, ...) are never mapped.

**Structure.** Names alone are ambiguous, so the tree decides:

* ``shoulder`` is the collar when a joint below it (within two levels) is an upper arm
  (cgspeed ``LeftShoulder -> LeftArm``), else the shoulder (3ds-Max ``LeftCollar ->
  LeftShoulder``); ``foot`` is the toe joint when the same side has an ``ankle``;
  ``hand`` is unmapped when the side has a ``wrist`` (ASF ``lwrist -> lhand``). Two joints
  claiming one SMPL-X joint: the one nearer the root keeps it (Rigify's ``thigh.L.001``).
* A limb joint without a recognised name is its parent's only (non-helper) child: the
  elbow is the upper-arm bone's child, the wrist the elbow's, the knee the hip's, the
  ankle the knee's.
* The pelvis is the joint named ``hips``/``pelvis``, else the common ancestor of the two
  hips. The spine joints are those on the path from the pelvis to the chest (the common
  ancestor of the two arms); the first becomes ``spine1``, the last ``spine3``, the
  middle one ``spine2``. Without a ``neck``/``head`` name (Rigify's ``spine.004-006``),
  the chest's non-arm chain gives them: its first joint the neck, its last the head.

:func:`missing_core_joints` lists which of :data:`CORE_JOINTS` a map lacks; the importer
refuses such a map rather than write a clip with rigid limbs.
"""

from __future__ import annotations

import itertools
import json
import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Final

from hoi_envs.motion.clip import CLIP_JOINTS
from hoi_envs.motion.importers.common import ImportFormatError

__all__ = [
    "CORE_JOINTS",
    "LIMB_WORDS",
    "detect_joint_map",
    "load_joint_map",
    "missing_core_joints",
    "split_name",
]

CORE_JOINTS: Final[tuple[str, ...]] = (
    "pelvis",
    "spine",
    "left_hip",
    "right_hip",
    "left_knee",
    "right_knee",
    "left_ankle",
    "right_ankle",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
    "neck",
    "head",
)
"""SMPL-X joints a body clip needs from a BVH (``spine``: any of ``spine1..3``); without
one of them a limb or the trunk would stay rigid. Collars and toes are optional."""

LIMB_WORDS: Final[Mapping[str, str]] = {
    **dict.fromkeys(("upleg", "upperleg", "thigh", "femur", "hip"), "hip"),
    **dict.fromkeys(("leg", "lowerleg", "lowleg", "knee", "shin", "calf", "tibia"), "knee"),
    **dict.fromkeys(("foot", "ankle"), "ankle"),
    **dict.fromkeys(("toebase", "toe", "toes", "ball"), "foot"),
    **dict.fromkeys(("collar", "clavicle"), "collar"),
    **dict.fromkeys(("arm", "upperarm", "humerus"), "shoulder"),
    "shoulder": "collar_or_shoulder",
    **dict.fromkeys(("forearm", "lowerarm", "elbow", "radius"), "elbow"),
    **dict.fromkeys(("hand", "wrist"), "wrist"),
}
"""Side-less limb words (joined, without digits) -> SMPL-X joint (without ``left_``)."""

_SPINE_WORDS: Final = frozenset(
    ("spine", "chest", "upperchest", "lowerback", "upperback", "thorax", "abdomen", "torso")
)
_NECK_WORDS: Final = frozenset(("neck", "lowerneck", "upperneck"))
_PELVIS_NAMES: Final = frozenset((("", "hips"), ("", "pelvis")))
_HELPER_WORDS: Final = frozenset(
    ("twist", "roll", "end", "nub", "site", "ik", "pole", "target", "helper", "top", "jnt",
     "joint", "share", "mch", "tweak", "bend")
)  # fmt: skip
_PREFIX_WORDS: Final = frozenset(("def", "org", "bip", "bip01", "bip001", "mixamorig", "b"))
_ASF_LIMBS: Final = frozenset(
    ("hipjoint", "femur", "tibia", "foot", "toes", "clavicle", "humerus", "radius", "wrist",
     "hand", "fingers", "thumb")
)  # fmt: skip
_CHAIN: Final = ("hip", "knee", "ankle"), ("collar", "shoulder", "elbow", "wrist")


def split_name(name: str) -> tuple[str, str, tuple[str, ...]]:
    """``(side, core, words)`` of a BVH joint name.

    ``side`` is ``"left"``, ``"right"`` or ``""``; ``core`` the remaining words joined
    without digits (``"upleg"``, ``"upperarm"``, ``"spine"``); ``words`` every lower-case word.

    >>> split_name("mixamorig:LeftForeArm")
    ('left', 'forearm', ('left', 'fore', 'arm'))
    >>> split_name("DEF-upper_arm.L")[:2], split_name("lfemur")[:2], split_name("calf_l")[:2]
    (('left', 'upperarm'), ('left', 'femur'), ('left', 'calf'))
    """
    base = name.rsplit(":", 1)[-1]
    parts = re.findall(r"[A-Z]+(?![a-z])|[A-Z]?[a-z]+|\d+", base)
    words = tuple(p.lower() for p in parts)
    side = ""
    rest: list[str] = []
    for w in words:
        if w in ("left", "l") and not side:
            side = "left"
        elif w in ("right", "r") and not side:
            side = "right"
        elif not w.isdigit() and w not in _PREFIX_WORDS:
            rest.append(w)
    if not side and len(rest) == 1 and rest[0][:1] in "lr" and rest[0][1:] in _ASF_LIMBS:
        side = "left" if rest[0][0] == "l" else "right"
        rest = [rest[0][1:]]
    return side, "".join(rest), words


def _role(name: str) -> tuple[str, str] | None:
    """``(side, role)`` of a limb joint by name alone (``None``: not a limb joint)."""
    side, core, words = split_name(name)
    if not side or _HELPER_WORDS.intersection(words) or core == "hipjoint":
        return None
    role = LIMB_WORDS.get(core)
    return (side, role) if role else None


class _Tree:
    def __init__(self, names: Sequence[str], parents: Sequence[int]) -> None:
        self.names, self.parents = list(names), list(parents)
        self.children: list[list[int]] = [[] for _ in names]
        for k, p in enumerate(parents):
            if p >= 0:
                self.children[p].append(k)

    def ancestors(self, k: int) -> list[int]:
        """``k`` and its ancestors, ``k`` first."""
        out = [k]
        while self.parents[out[-1]] >= 0:
            out.append(self.parents[out[-1]])
        return out

    def common_ancestor(self, a: int, b: int) -> int:
        up = set(self.ancestors(a))
        return next(k for k in self.ancestors(b) if k in up)

    def descendants(self, k: int, depth: int) -> list[int]:
        out, level = [], [k]
        for _ in range(depth):
            level = [c for j in level for c in self.children[j]]
            out += level
        return out

    def helper(self, k: int) -> bool:
        return bool(_HELPER_WORDS.intersection(split_name(self.names[k])[2]))


def _limbs(tree: _Tree) -> dict[str, int]:
    """SMPL-X limb joint -> BVH joint index (names, then structure)."""
    roles: dict[int, tuple[str, str]] = {}
    for k, name in enumerate(tree.names):
        r = _role(name)
        if r is not None:
            roles[k] = r
    cores = {(s, split_name(tree.names[k])[1]) for k, (s, _) in roles.items()}
    out: dict[str, int] = {}
    for k in sorted(roles, key=lambda j: len(tree.ancestors(j))):  # nearer the root first
        side, role = roles[k]
        core = split_name(tree.names[k])[1]
        if role == "collar_or_shoulder":
            below = {roles[c][1] for c in tree.descendants(k, 2) if c in roles}
            role = "collar" if "shoulder" in below else "shoulder"
        elif core == "foot" and (side, "ankle") in cores:
            role = "foot"
        elif core == "hand" and (side, "wrist") in cores:
            continue
        out.setdefault(f"{side}_{role}", k)
    # Structure: an unnamed limb joint is its parent's only non-helper child.
    for side in ("left", "right"):
        for chain in _CHAIN:
            for upper, lower in itertools.pairwise(chain):
                a, b = f"{side}_{upper}", f"{side}_{lower}"
                if a in out and b not in out:
                    kids = [c for c in tree.children[out[a]] if not tree.helper(c)]
                    if len(kids) == 1 and kids[0] not in out.values():
                        out[b] = kids[0]
    return out


def _path(tree: _Tree, top: int, bottom: int) -> list[int]:
    """Joints strictly below ``top`` down to ``bottom`` (inclusive), top first."""
    up = tree.ancestors(bottom)
    return list(reversed(up[: up.index(top)])) if top in up else []


def detect_joint_map(names: Sequence[str], parents: Sequence[int]) -> dict[str, str]:
    """BVH joint name -> SMPL-X joint for a hierarchy (module docstring).

    Args:
        names: Joint names in file order.
        parents: Parent index per joint (-1 for the root).

    Returns:
        The map (possibly partial: check it with :func:`missing_core_joints`).
    """
    tree = _Tree(names, parents)
    limbs = _limbs(tree)
    smplx: dict[str, int] = dict(limbs)
    pelvis = next((k for k, n in enumerate(names) if split_name(n)[:2] in _PELVIS_NAMES), None)
    if pelvis is None and "left_hip" in limbs and "right_hip" in limbs:
        pelvis = tree.common_ancestor(limbs["left_hip"], limbs["right_hip"])
    if pelvis is None:
        pelvis = 0
    smplx["pelvis"] = pelvis
    arm = [limbs.get(f"{s}_collar", limbs.get(f"{s}_shoulder")) for s in ("left", "right")]
    necks = [k for k, n in enumerate(names) if split_name(n)[1] in _NECK_WORDS]
    heads = [k for k, n in enumerate(names) if split_name(n)[1] == "head" and not tree.helper(k)]
    if None not in arm:
        chest = tree.common_ancestor(arm[0], arm[1])
        spine = [k for k in _path(tree, pelvis, chest) if not tree.helper(k)]
        if spine:
            smplx["spine1"], smplx["spine3"] = spine[0], spine[-1]
            if len(spine) >= 3:
                smplx["spine2"] = spine[len(spine) // 2]
        if not necks or not heads:
            above = [c for c in tree.children[chest] if c not in tree.ancestors(arm[0])
                     and c not in tree.ancestors(arm[1]) and not tree.helper(c)]  # fmt: skip
            chain: list[int] = []
            while len(above) == 1:
                chain.append(above[0])
                above = [c for c in tree.children[above[0]] if not tree.helper(c)]
            if chain and not necks:
                necks = chain[:1]
            if len(chain) >= 2 and not heads:
                heads = chain[-1:]
    else:
        spine = [k for k, n in enumerate(names) if split_name(n)[1] in _SPINE_WORDS]
        if spine:
            smplx["spine1"], smplx["spine3"] = spine[0], spine[-1]
    if necks:
        smplx["neck"] = necks[0]
    if heads:
        smplx["head"] = heads[0]
    out: dict[str, str] = {}
    for joint, k in sorted(smplx.items(), key=lambda t: t[1]):
        out.setdefault(names[k], joint)
    return out


def missing_core_joints(joint_map: Mapping[str, str]) -> list[str]:
    """Which of :data:`CORE_JOINTS` no entry of ``joint_map`` (BVH -> SMPL-X) maps to."""
    have = set(joint_map.values())
    if have & {"spine1", "spine2", "spine3"}:
        have.add("spine")
    return [j for j in CORE_JOINTS if j not in have]


def load_joint_map(path: str | os.PathLike) -> dict[str, str]:
    """A joint map file: a YAML or JSON mapping of BVH joint name -> SMPL-X joint name.

    Raises:
        FileNotFoundError: ``path`` is not a file.
        ImportFormatError: Unreadable, not a mapping of strings, or an unknown SMPL-X name
            (the message names the file and the valid names).
    """
    path = Path(path)
    if not path.is_file():
        what = "a directory, not a file" if path.is_dir() else "no such file"
        raise FileNotFoundError(f"joint map {path}: {what}")
    text = path.read_text(encoding="utf-8", errors="replace")
    try:
        if path.suffix.lower() == ".json":
            data = json.loads(text)
        else:
            import yaml

            data = yaml.safe_load(text)
    except Exception as exc:  # json / yaml raise their own error types
        raise ImportFormatError(f"joint map {path}: not valid YAML/JSON ({exc})") from exc
    if not isinstance(data, dict) or not all(
        isinstance(k, str) and isinstance(v, str) for k, v in data.items()
    ):
        raise ImportFormatError(
            f"joint map {path}: must be a mapping of BVH joint name -> SMPL-X joint name "
            f"(strings), e.g. 'LeftUpLeg: left_hip'"
        )
    valid = ("pelvis", *CLIP_JOINTS)
    bad = sorted(v for v in data.values() if v not in valid)
    if bad:
        raise ImportFormatError(f"joint map {path}: unknown SMPL-X joints {bad}; valid: {valid}")
    return dict(data)
