"""The user's SMPL-X mesh as the metrics' "vertices": posed per frame of a motion record.

With the user's own SMPL-X model file (licensed, never shipped) the evaluation protocol
measures on the paper's vertices: the SMPL-X mesh posed by linear blend skinning of the
record's parameters and ``betas`` (:class:`~smplx_assets.smplx.lbs.SMPLXPoser`). The
right-hand vertices are those whose largest skinning weight is on the right wrist or a
finger, the foot vertices those on the ankles and feet.
"""

from __future__ import annotations

from pathlib import Path
from typing import Final

import numpy as np

from hoi_envs.motion.export import MotionRecord
from smplx_assets.smplx.lbs import SMPLXPoser
from smplx_assets.smplx.model_file import SMPLXModelError, load_smplx_arrays

SMPLX_CHUNK_FRAMES: Final[int] = 32
"""Frames posed at once (bounds the memory of the full ``(frames, V, 3)`` vertices; only the
hand / foot subsets and the lowest height are kept)."""


class SMPLXVertices:
    """Posed SMPL-X mesh points of motion records, from one model file.

    Args:
        model_path: The user's SMPL-X ``.npz`` model file.

    Attributes:
        hand_mask: ``(V,)`` right-hand vertices.
        foot_mask: ``(V,)`` ankle and foot vertices.
        hand_faces: Faces whose three corners are all hand vertices, indexing the hand
            vertices in ``hand_mask`` order (the open right-hand submesh).

    Raises:
        SMPLXModelError: If the file is not a valid SMPL-X model (for skinning, too).
        ValueError: If no vertex is skinned mostly to the right hand or to the feet.
    """

    def __init__(self, model_path: str | Path) -> None:
        self.model_path = Path(model_path)
        self._arrays = load_smplx_arrays(self.model_path)
        self._posers: dict[bytes, SMPLXPoser] = {}
        try:
            poser = self.poser(np.zeros(0))
        except ValueError as exc:  # the poser's checks name the array, not the file
            raise SMPLXModelError(f"SMPL-X model {self.model_path}: {exc}") from exc
        self.hand_mask = poser.hand_vertex_mask()
        self.foot_mask = poser.foot_vertex_mask()
        self.hand_faces = poser.submesh_faces(self.hand_mask)
        for name, mask in (("right-hand", self.hand_mask), ("foot", self.foot_mask)):
            if not mask.any():
                raise ValueError(
                    f"SMPL-X model {self.model_path}: no vertex has its largest skinning "
                    f"weight on a {name} joint (key 'weights'); cannot evaluate on it"
                )

    def poser(self, betas: np.ndarray) -> SMPLXPoser:
        """The poser of ``betas`` (empty: the model's mean shape), built once per value."""
        b = np.asarray(betas, dtype=np.float64)
        key = b.tobytes()
        if key not in self._posers:
            self._posers[key] = SMPLXPoser(self._arrays, b if b.size else None)
        return self._posers[key]

    def points(self, record: MotionRecord) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Lowest mesh height ``(T,)``, foot ``(T, Nf, 3)`` and hand ``(T, Nh, 3)`` vertices."""
        poser = self.poser(record.betas)
        n = record.n_frames
        lowest = np.empty(n)
        foot = np.empty((n, int(self.foot_mask.sum()), 3))
        hand = np.empty((n, int(self.hand_mask.sum()), 3))
        for s in range(0, n, SMPLX_CHUNK_FRAMES):
            sl = slice(s, min(n, s + SMPLX_CHUNK_FRAMES))
            verts = poser.pose(
                record.global_orient[sl],
                record.body_pose[sl],
                record.right_hand_pose[sl],
                record.transl[sl],
                left_hand_pose=record.left_hand_pose[sl],
            )
            lowest[sl] = verts[..., 2].min(axis=1)
            foot[sl] = verts[:, self.foot_mask]
            hand[sl] = verts[:, self.hand_mask]
        return lowest, foot, hand
