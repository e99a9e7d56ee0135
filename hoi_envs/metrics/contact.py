"""Contact ratio (CR), paper section 5.2.2 / appendix C.1.

"The ratio of hand vertices that are within 5 mm of the object mesh, averaged over the
sequence." A vertex is in contact when its signed distance to the object surface is at most
:data:`CONTACT_THRESHOLD`. NOTE: vertices *inside* the object (negative distance) count as
in contact, as "within 5 mm of the mesh" reads for a solid object; this is why a hand that
penetrates the object can score a high CR (the paper remarks on this for GOAL).
"""

from __future__ import annotations

from typing import Final

import numpy as np
import trimesh

from hoi_envs.metrics._validation import check_non_negative, points_by_frame
from hoi_envs.metrics.sdf import ObjectSDF

CONTACT_THRESHOLD: Final[float] = 0.005
"""Distance (m) to the object surface within which a hand vertex is in contact (paper: 5 mm)."""


def signed_distance(points: np.ndarray, obj: ObjectSDF | trimesh.Trimesh) -> np.ndarray:
    """Signed distance (negative inside) of ``(M, 3)`` points to an SDF grid or mesh.

    NOTE: trimesh's ``signed_distance`` is positive *inside*; it is negated here so that
    both object kinds share the grid's negative-inside convention.
    """
    if isinstance(obj, ObjectSDF):
        return obj(points)
    if isinstance(obj, trimesh.Trimesh):
        return -trimesh.proximity.signed_distance(obj, points)
    raise ValueError(f"obj must be an ObjectSDF or trimesh.Trimesh, got {type(obj).__name__}")


def contact_ratio(
    hand_points: np.ndarray,
    obj: ObjectSDF | trimesh.Trimesh,
    threshold: float = CONTACT_THRESHOLD,
) -> float:
    """Share of hand points within ``threshold`` of the object, averaged over frames.

    ``CR = (1/T) sum_t (1/N) #{v in V_t : sdf(v) <= threshold}``.

    Args:
        hand_points: ``(N, 3)`` or ``(T, N, 3)`` hand vertices in the object's frame (for an
            SDF grid) or the mesh's frame.
        obj: The object as an :class:`ObjectSDF` (fast) or a watertight trimesh (exact).
        threshold: Contact distance (m).

    Returns:
        CR in ``[0, 1]``.

    Raises:
        ValueError: On malformed points, a negative threshold or an unknown object type.
    """
    pts = points_by_frame(hand_points, "hand_points")
    threshold = check_non_negative(threshold, "threshold")
    d = signed_distance(pts.reshape(-1, 3), obj).reshape(pts.shape[:2])
    return float(np.mean(np.mean(d <= threshold, axis=1)))
