"""The physics grasp test of kinematic motions (paper appendix C.1).

One frame's pose is initialised in simulation *without the table* (the scene of
:class:`~hoi_envs.metrics.protocol.MotionEvaluator`'s ``grasp_model``), the PD targets are
the frame's hinge angles, and for ``hold_s`` seconds the object must not drop to the
ground (:func:`~hoi_envs.metrics.grasp_success_from_track`) nor fall by more than
:data:`GRASP_MAX_DROP`.
"""

from __future__ import annotations

from typing import Any, Final

import mujoco
import numpy as np

from hoi_envs.metrics.grasp import GRASP_HOLD_S, grasp_success_from_track
from smplx_assets.humanoid.mjcf import PHYSICS_TIMESTEP

GRASP_SIM_HZ: Final[int] = 30
"""Rate (Hz) at which the grasp test records the object track (the policy rate)."""

GRASP_MAX_DROP: Final[float] = 0.05
"""Fall (m) of the object's lowest point during the grasp test that counts as a drop (ours).

The paper's criterion, "does not drop to the ground within 0.5 s", assumes objects near
table height: from 0.75 m a released object reaches the ground in 0.39 s. Held higher
(from 1.23 m up) a released object is still in the air after 0.5 s, so a fall of more than
5 cm -- 0.1 s of free fall, beyond the sag of an arm under PD holding the load (~1 cm) --
also counts as dropped."""


def object_mesh_vertices(model: mujoco.MjModel) -> tuple[np.ndarray, list[np.ndarray]]:
    """The colliding mesh geoms of body ``object`` and their vertices (geom frame).

    Returns:
        Geom ids ``(G,)`` and one ``(n_g, 3)`` vertex array per geom.
    """
    obj = model.body("object").id
    geoms = [
        g
        for g in range(model.ngeom)
        if model.geom_bodyid[g] == obj
        and model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH
        and model.geom_contype[g] != 0
    ]
    verts = []
    for g in geoms:
        mid = int(model.geom_dataid[g])
        a, n = model.mesh_vertadr[mid], model.mesh_vertnum[mid]
        # NOTE: mesh_vert is stored in the geom frame (MuJoCo re-centres meshes).
        verts.append(model.mesh_vert[a : a + n].astype(np.float64))
    return np.array(geoms, dtype=int), verts


def hold_test(
    model: mujoco.MjModel,
    qpos: np.ndarray,
    *,
    hold_s: float = GRASP_HOLD_S,
    fix_root: bool = True,
    max_drop: float = GRASP_MAX_DROP,
) -> dict[str, Any]:
    """Hold one pose under PD for ``hold_s`` and track the object's lowest point.

    Args:
        model: A table-free scene with the humanoid (free joint ``root``) and body
            ``object``.
        qpos: ``(nq,)`` state to start from; its hinge angles are the PD targets.
        hold_s: Duration (s) (paper: 0.5).
        fix_root: Hold the pelvis in place: a kinematic pose that floats or penetrates
            the floor would otherwise fall or be thrown by ground contacts, failing the
            grasp for reasons that are not the grasp's.
        max_drop: See :data:`GRASP_MAX_DROP`.

    Returns:
        ``success`` (off the ground throughout and a fall below ``max_drop``),
        ``off_ground`` (the paper's criterion alone), ``drop`` (m, largest fall of the
        object's lowest point), ``start_height`` (m), ``unstable`` (physics diverged) and
        ``frames``.
    """
    d = mujoco.MjData(model)
    d.qpos[:] = qpos
    d.qvel[:] = 0.0
    act_q = model.jnt_qposadr[model.actuator_trnid[:, 0]]
    lo, hi = model.actuator_ctrlrange.T
    d.ctrl[:] = np.clip(qpos[act_q], lo, hi)
    root = model.joint("root")
    qa, va = int(root.qposadr[0]), int(root.dofadr[0])
    root_q = np.array(qpos[qa : qa + 7], dtype=float)
    geoms, verts = object_mesh_vertices(model)

    def lowest() -> float:
        return min(
            float((v @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g])[:, 2].min())
            for g, v in zip(geoms, verts)
        )

    substeps = round(1.0 / (GRASP_SIM_HZ * PHYSICS_TIMESTEP))
    n_frames = int(np.ceil(hold_s * GRASP_SIM_HZ - 1e-9)) + 1
    mujoco.mj_forward(model, d)
    track = [lowest()]
    for _ in range(n_frames - 1):
        for _ in range(substeps):
            if fix_root:
                d.qpos[qa : qa + 7] = root_q
                d.qvel[va : va + 6] = 0.0
            mujoco.mj_step(model, d)
        mujoco.mj_kinematics(model, d)
        if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
            return {"success": False, "drop": float("nan"), "start_height": track[0],
                    "unstable": True, "frames": len(track)}  # fmt: skip
        track.append(lowest())
    off_ground = grasp_success_from_track(
        np.array(track), GRASP_SIM_HZ, table_height=None, hold_s=hold_s
    )
    drop = track[0] - min(track)
    success = off_ground and drop < max_drop
    return {"success": bool(success), "off_ground": bool(off_ground), "drop": drop,
            "start_height": track[0], "unstable": False, "frames": len(track)}  # fmt: skip
