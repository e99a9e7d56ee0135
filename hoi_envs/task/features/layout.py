"""Index tables and output layouts of the state features (names -> sizes, in order).

``*_STRUCTURE`` maps each block of a feature vector to its size, in order (for an env's
``observation_structure``); ``*_SIZE`` is the total. Index tables are read-only arrays of
indices into :data:`~smplx_assets.humanoid.skeleton.HUMANOID_JOINTS`.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Final

import numpy as np

from smplx_assets.humanoid.skeleton import (
    BODY_JOINTS,
    FINGERTIPS,
    HAND_JOINTS,
    HUMANOID_JOINTS,
    HUMANOID_PARENTS,
    KEY_BODY_JOINTS,
)

# ----------------------------------------------------------------------------- indices
__all__ = [
    "BODY_DISC_FEATURES_SIZE",
    "BODY_DISC_FEATURES_STRUCTURE",
    "BODY_FEATURES_SIZE",
    "BODY_FEATURES_STRUCTURE",
    "BODY_NONROOT_INDICES",
    "BODY_NONROOT_PARENTS",
    "CONTACT_BODIES",
    "CONTACT_HAND_INDICES",
    "CONTACT_OBJECT_INDEX",
    "CONTACT_TABLE_INDEX",
    "HAND_DISC_FEATURES_SIZE",
    "HAND_DISC_FEATURES_STRUCTURE",
    "HAND_FEATURES_SIZE",
    "HAND_FEATURES_STRUCTURE",
    "HAND_FINGER_PARENTS",
    "HAND_JOINT_INDICES",
    "HOI_FEATURES_SIZE",
    "HOI_FEATURES_STRUCTURE",
    "KEY_BODY_INDICES",
    "N_BODY_JOINTS",
    "N_CONTACT_BODIES",
    "N_FINGERTIPS",
    "N_HAND_JOINTS",
    "N_HUMANOID_JOINTS",
    "OBJECT_FEATURES_SIZE",
    "OBJECT_FEATURES_STRUCTURE",
    "ROOT_INDEX",
    "WRIST_PARENT_INDEX",
    "feature_sizes",
]

N_HUMANOID_JOINTS: Final[int] = len(HUMANOID_JOINTS)  # 37
N_BODY_JOINTS: Final[int] = len(BODY_JOINTS)  # 22, pelvis first
N_HAND_JOINTS: Final[int] = len(HAND_JOINTS)  # 16, right_wrist first
N_FINGERTIPS: Final[int] = len(FINGERTIPS)  # 5
ROOT_INDEX: Final[int] = 0

BODY_NONROOT_INDICES: Final = np.arange(1, N_BODY_JOINTS)
"""The 21 body joints after the pelvis, as indices into ``HUMANOID_JOINTS``."""
BODY_NONROOT_PARENTS: Final = np.array(HUMANOID_PARENTS[1:N_BODY_JOINTS])
"""Parent (index into ``HUMANOID_JOINTS``) of each of the 21 non-root body joints."""
KEY_BODY_INDICES: Final = np.array([HUMANOID_JOINTS.index(n) for n in KEY_BODY_JOINTS])
"""The 10 key joints of the body discriminator, as indices into ``HUMANOID_JOINTS``."""
HAND_JOINT_INDICES: Final = np.array([HUMANOID_JOINTS.index(n) for n in HAND_JOINTS])
"""The 16 hand joints (wrist first), as indices into ``HUMANOID_JOINTS``."""
WRIST_PARENT_INDEX: Final[int] = HUMANOID_PARENTS[HUMANOID_JOINTS.index("right_wrist")]
"""``right_elbow``: the wrist's parent in the full body."""
HAND_FINGER_PARENTS: Final = np.array(
    [HAND_JOINTS.index(HUMANOID_JOINTS[HUMANOID_PARENTS[i]]) for i in HAND_JOINT_INDICES[1:]]
)
"""Parent of each of the 15 finger joints, as an index into ``HAND_JOINTS``."""

for _a in (
    BODY_NONROOT_INDICES,
    BODY_NONROOT_PARENTS,
    KEY_BODY_INDICES,
    HAND_JOINT_INDICES,
    HAND_FINGER_PARENTS,
):
    _a.setflags(write=False)  # shared index tables: read-only
del _a

# ------------------------------------------------------------------- contact layout
CONTACT_BODIES: Final[tuple[str, ...]] = (*HUMANOID_JOINTS, "object", "table")
"""The 39 entries of the net contact force vector ``f``: 37 humanoid bodies, object, table."""
N_CONTACT_BODIES: Final[int] = len(CONTACT_BODIES)  # 39
CONTACT_OBJECT_INDEX: Final[int] = CONTACT_BODIES.index("object")  # 37
CONTACT_TABLE_INDEX: Final[int] = CONTACT_BODIES.index("table")  # 38
CONTACT_HAND_INDICES: Final = HAND_JOINT_INDICES
"""The 16 hand bodies in the contact vector (its first 37 entries follow ``HUMANOID_JOINTS``)."""

# ------------------------------------------------------------------ output layouts
HAND_FEATURES_STRUCTURE: Final = MappingProxyType(
    {"hand_local_rot": 16 * 6, "hand_local_angvel": 16 * 3, "hand_joint_pos": 16 * 3}
)
HAND_DISC_FEATURES_STRUCTURE: Final = MappingProxyType(
    {"hand_local_rot": 16 * 6, "hand_local_angvel": 16 * 3, "fingertip_pos": 5 * 3}
)
BODY_FEATURES_STRUCTURE: Final = MappingProxyType(
    {
        "body_rot": 21 * 6,
        "body_angvel": 21 * 3,
        "body_pos": 21 * 3,
        "body_linvel": 21 * 3,
        "root_height": 1,
        "root_linvel": 3,
    }
)
BODY_DISC_FEATURES_STRUCTURE: Final = MappingProxyType(
    {
        "body_local_rot": 21 * 6,
        "body_local_angvel": 21 * 3,
        "key_joint_pos": 10 * 3,
        "root_height": 1,
        "root_linvel": 3,
        "root_tilt": 6,
    }
)
OBJECT_FEATURES_STRUCTURE: Final = MappingProxyType(
    {"object_pos": 3, "object_rot": 6, "object_linvel": 3, "object_angvel": 3}
)
HOI_FEATURES_STRUCTURE: Final = MappingProxyType(
    {
        **OBJECT_FEATURES_STRUCTURE,
        "goal_position": 16 * 3,
        "goal_rotation": 16 * 6,
        "target_contacts": 16,
        "achieved_contacts": 16,
        "goal_trajectory": 6,
        "contact_forces": N_CONTACT_BODIES,
        "wrist_table_distance": 1,
        "phase": 1,
    }
)
HAND_FEATURES_SIZE: Final[int] = sum(HAND_FEATURES_STRUCTURE.values())  # 192
HAND_DISC_FEATURES_SIZE: Final[int] = sum(HAND_DISC_FEATURES_STRUCTURE.values())  # 159
BODY_FEATURES_SIZE: Final[int] = sum(BODY_FEATURES_STRUCTURE.values())  # 319
BODY_DISC_FEATURES_SIZE: Final[int] = sum(BODY_DISC_FEATURES_STRUCTURE.values())  # 229
OBJECT_FEATURES_SIZE: Final[int] = sum(OBJECT_FEATURES_STRUCTURE.values())  # 15
HOI_FEATURES_SIZE: Final[int] = sum(HOI_FEATURES_STRUCTURE.values())  # 238


def feature_sizes() -> dict[str, int]:
    """Output size of every feature function, keyed by feature name."""
    return {
        "hand": HAND_FEATURES_SIZE,
        "hand_disc": HAND_DISC_FEATURES_SIZE,
        "body": BODY_FEATURES_SIZE,
        "body_disc": BODY_DISC_FEATURES_SIZE,
        "object": OBJECT_FEATURES_SIZE,
        "hoi": HOI_FEATURES_SIZE,
    }
