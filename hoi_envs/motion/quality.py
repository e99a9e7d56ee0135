"""Quality figures of clips: ground penetration, floating, foot skating, joint limits.

Measured on our humanoid's collision geometry with MuJoCo forward kinematics (``body``
variant of the neutral body): the lowest point of every geom (exact for boxes, capsules
and spheres) gives the ground distance; the corners of the four foot boxes (heel-to-ball
and toe boxes of both feet) give the foot skating of :func:`hoi_envs.metrics.ground.
foot_skating` (a foot point within 5 cm of the ground moving faster than 0.1 m/s).
Joint-limit violations are the hinge values :func:`~hoi_envs.motion.clip.to_qpos` had to
clip.

Bounds the default library is held to (tests pin them):
:data:`PENETRATION_BOUND`, :data:`SKATING_BOUND`, :data:`LOCOMOTION_SKATING_BOUND`.
"""

from __future__ import annotations

from typing import Final

import mujoco
import numpy as np

from hoi_envs.metrics.ground import foot_skating, ground_distance
from hoi_envs.motion.clip import MotionClip, to_qpos

PENETRATION_BOUND: Final[float] = 0.01
"""Largest ground penetration (m) of any body point in any frame of a default body clip."""
FLOATING_BOUND: Final[float] = 0.01
"""Largest mean floating height (m) of the lowest point of a default procedural clip."""
SKATING_BOUND: Final[float] = 0.20
"""Largest foot-skating share (fraction of frames) of a default non-locomotion clip."""
LOCOMOTION_SKATING_BOUND: Final[float] = 0.30
"""Largest foot-skating share of a default locomotion clip (walk, run, turn, step)."""
LOCOMOTION_WORDS: Final[tuple[str, ...]] = ("walk", "run", "turn", "step", "spin")
"""A clip whose name contains one of these words is a locomotion clip."""
FOOT_BODIES: Final[tuple[str, ...]] = ("left_ankle", "left_foot", "right_ankle", "right_foot")
"""Bodies whose box geoms are the feet (heel-to-ball box on the ankle body, toe box)."""

_BOX_SIGNS: Final = np.array(
    [[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float
)


def is_locomotion(name: str) -> bool:
    """Whether a clip (by name) is a locomotion clip (bound: :data:`LOCOMOTION_SKATING_BOUND`)."""
    return any(w in name for w in LOCOMOTION_WORDS)


def skating_bound(name: str) -> float:
    """The foot-skating bound a default clip is held to."""
    return LOCOMOTION_SKATING_BOUND if is_locomotion(name) else SKATING_BOUND


class BodyGeometry:
    """FK of the neutral ``body``-variant humanoid: lowest points and foot box corners."""

    def __init__(self) -> None:
        from smplx_assets.humanoid.body import neutral_body
        from smplx_assets.humanoid.mjcf import build_humanoid
        from smplx_assets.humanoid.pose import PoseConverter

        self.model = build_humanoid(variant="body")
        self.data = mujoco.MjData(self.model)
        self.converter = PoseConverter(self.model, neutral_body().smplx_pelvis)
        m = self.model
        self.geoms = np.arange(m.ngeom)
        foot_ids = {m.body(b).id for b in FOOT_BODIES}
        self.foot_geoms = np.array(
            [
                g
                for g in range(m.ngeom)
                if m.geom_bodyid[g] in foot_ids and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX
            ]
        )

    def forward(self, qpos: np.ndarray) -> None:
        """Set ``qpos`` and run kinematics."""
        self.data.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, self.data)

    def lowest_z(self) -> float:
        """Height of the lowest point of any geom in the current state."""
        m, d = self.model, self.data
        R = d.geom_xmat.reshape(-1, 3, 3)
        z = d.geom_xpos[:, 2].copy()
        size = m.geom_size
        t = m.geom_type
        box = t == mujoco.mjtGeom.mjGEOM_BOX
        cap = t == mujoco.mjtGeom.mjGEOM_CAPSULE
        sph = t == mujoco.mjtGeom.mjGEOM_SPHERE
        z[box] -= np.abs(R[box, 2, :] * size[box]).sum(axis=1)
        z[cap] -= np.abs(R[cap, 2, 2]) * size[cap, 1] + size[cap, 0]
        z[sph] -= size[sph, 0]
        return float(z.min())

    def foot_points(self) -> np.ndarray:
        """``(8 * n_boxes, 3)`` world corners of the foot boxes in the current state."""
        d, m = self.data, self.model
        g = self.foot_geoms
        R = d.geom_xmat[g].reshape(-1, 3, 3)
        local = _BOX_SIGNS[None] * m.geom_size[g][:, None, :]
        return (d.geom_xpos[g][:, None, :] + local @ R.transpose(0, 2, 1)).reshape(-1, 3)

    def track(self, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per frame: lowest geom height ``(T,)`` and foot corners ``(T, N, 3)``."""
        low, feet = [], []
        for q in qpos:
            self.forward(q)
            low.append(self.lowest_z())
            feet.append(self.foot_points())
        return np.array(low), np.stack(feet)


_GEOMETRY: BodyGeometry | None = None


def body_geometry() -> BodyGeometry:
    """The shared :class:`BodyGeometry` (created on first use)."""
    global _GEOMETRY
    if _GEOMETRY is None:
        _GEOMETRY = BodyGeometry()
    return _GEOMETRY


def body_clip_quality(clip: MotionClip) -> dict[str, float]:
    """Quality figures of a body clip (all "larger is worse").

    Returns:
        ``penetration_max_m`` (deepest ground penetration of any geom, >= 0),
        ``floating_mean_m`` (mean height of the lowest point where it floats, over all
        frames), ``skating_share`` (foot skating, fraction of frames),
        ``limit_violations`` (hinge values clipped into the limits) and
        ``limit_violation_max_rad``.
    """
    geo = body_geometry()
    conv = to_qpos(clip, geo.model, geo.converter)
    low, feet = geo.track(conv.qpos)
    gd = ground_distance(low)
    skating = foot_skating(feet, clip.fps) if clip.n_frames > 1 else 0.0
    return {
        "penetration_max_m": float(max(-low.min(), 0.0)),
        "floating_mean_m": gd.floating,
        "skating_share": float(skating),
        "limit_violations": float(conv.n_clipped),
        "limit_violation_max_rad": conv.max_violation,
    }


_HAND: tuple[mujoco.MjModel, object] | None = None


def hand_clip_quality(clip: MotionClip) -> dict[str, float]:
    """Joint-limit figures of a finger clip on the ``hand`` variant."""
    from smplx_assets.humanoid.body import neutral_body
    from smplx_assets.humanoid.mjcf import build_humanoid
    from smplx_assets.humanoid.pose import PoseConverter

    global _HAND
    if _HAND is None:
        model = build_humanoid(variant="hand")
        _HAND = (model, PoseConverter(model, neutral_body().smplx_pelvis))
    conv = to_qpos(clip, *_HAND)
    return {
        "limit_violations": float(conv.n_clipped),
        "limit_violation_max_rad": conv.max_violation,
    }
