"""Grasped starts of FullBodyGrasp-v0: the episode begins with the object in the right hand.

A training curriculum for stage 2 (ours; the paper always starts standing away from the
table). A share of the episodes begins at the grasp stance (the object
``GRASP_STANCE_DISTANCE`` in front of the humanoid at the reference's reach yaw, without the
start's position and yaw noise: with noise the IK turns the hand further off and more
starts fail the tilt test), the spine and right arm posed by the reach IK
(:class:`~hoi_envs.envs.reach_start.ReachStart`, no retreat) so that the hand sits at the
episode's grasp reference, the fingers at the reference's hinge angles, and the object
moved into the hand: the pose that puts the reference's wrist at the hand's actual wrist
(the IK leaves the hand 1-3 cm off the reference, so the object moves to the hand instead,
and turns with the hand's orientation error: up to :data:`GRASPED_MAX_TILT` is kept). The
table is moved to meet the object's lowest point, so the object rests on it and lifting it
is still the task. Stage 2 then sees holding, lifting and
carrying from the first updates on, instead of only after a grasp of the free object was
made by chance -- with positive per-step rewards a policy that has never held the free
object learns to keep away from it (measured on two stage-2 runs from standing starts).

Why the hand is posed at the reference's hinges, penetration included: the synthesiser
stores a reference pose half-way between the settled finger angles and the squeezing
targets (:data:`~hoi_envs.grasp.candidate.REFERENCE_SQUEEZE_FRACTION`), so its replay starts
with the fingertips 5-13 mm inside the object and that penetration is the grip. Placed this
way in the humanoid's hand (PD targets = the current pose, the table taken away), the object
stayed in the hand for 0.5 s with 1-5 mm of slip in 44 of 44 accepted starts of the box,
cylinder, sphere and procedural mug (measured); a start backed off to remove the
penetration lost the grip.

A pose is rejected (the episode starts plainly standing) when the wrist ends farther than
:data:`~hoi_envs.envs.reach_start.REACH_TOLERANCE` from the reference, fewer than
:data:`GRASPED_MIN_CONTACTS` hand bodies touch the object, or a humanoid body other than
the hand penetrates the object by more than
:data:`~hoi_envs.envs.reach_start.PENETRATION_TOLERANCE` (the forearm, say), or the object
tilts by more than :data:`GRASPED_MAX_TILT`.
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np

from hoi_envs.grasp.reference import GraspReference

GRASPED_MIN_CONTACTS: Final[int] = 2
"""Fewest hand bodies touching the object for a grasped start to be kept (the
synthesiser's own floor for a reference: two contacts, the thumb or the palm among them)."""


GRASPED_MAX_TILT: Final[float] = math.radians(45.0)
"""Largest tilt (rad) of the object's vertical axis in a kept grasped start. The reach IK
places the wrist and two knuckles; where it misses the knuckles by 2-3 cm the hand is
turned by tens of degrees, and the object moved into it tilts with it. Measured from the
grasp stance at each reference's reach yaw: box 1 deg (both references), procedural mug
15 and 18 deg (2 of 4; the others 75-150), sphere 22-31 deg (2 of 4; the others 48-80),
cylinder 30-39 deg (1 of 4; the others 81-97). 45 deg keeps at least one reference of
each of these objects, resting on an edge where it is tilted (the table meets its lowest
point)."""


def tilt(rot: np.ndarray) -> float:
    """Angle (rad) between the body z axis of rotation ``rot`` (3, 3) and the world's."""
    return float(math.acos(min(1.0, max(-1.0, float(rot[2, 2])))))


def object_pose_in_hand(
    wrist_pos: np.ndarray, wrist_rot: np.ndarray, ref: GraspReference
) -> tuple[np.ndarray, np.ndarray]:
    """The object's world pose that puts ``ref``'s wrist at the given wrist pose.

    Args:
        wrist_pos: (3,) world position of the wrist body.
        wrist_rot: (3, 3) world rotation of the wrist body.
        ref: The grasp reference (wrist pose in the object frame).

    Returns:
        ``(position (3,), rotation (3, 3))`` of the object body in the world.
    """
    rot = np.asarray(wrist_rot, dtype=float) @ ref.wrist_rot_obj.T
    pos = np.asarray(wrist_pos, dtype=float) - rot @ ref.wrist_pos_obj
    return pos, rot


def lowest_point(points_obj: np.ndarray, pos: np.ndarray, rot: np.ndarray) -> float:
    """Lowest world height (m) of the object points ``points_obj`` (N, 3) at pose ``pos, rot``."""
    return float(np.min(points_obj @ np.asarray(rot)[2]) + pos[2])
