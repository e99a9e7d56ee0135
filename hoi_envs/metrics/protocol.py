"""The paper's evaluation protocol (section 5.2.2, appendix C.1) on any motion.

A motion -- a policy rollout, a reference clip, or a file from another method in our export
format (:mod:`hoi_envs.motion.export`) -- is replayed kinematically in our full scene: per frame
``qpos`` is set from the SMPL-X parameters and the object pose, then ``mj_kinematics``. The
metric pure functions of :mod:`hoi_envs.metrics` are evaluated on what that gives:

* "vertices" are points sampled by area on the humanoid's collision geoms
  (:func:`~hoi_envs.metrics.sample_geom_surface_points`): all of them for the ground
  distance GD, those of the ankles and feet for foot skating FS, those of the 16 hand
  bodies (right wrist + fingers) for the contact ratio CR and the depth ID;
* the solid hand of the interpenetration volume IV is the union of the hand geoms
  (:func:`~hoi_envs.metrics.shapes_from_mujoco`), the object is a signed-distance grid
  (:class:`~hoi_envs.metrics.ObjectSDF`, cached on disk per object) posed per frame. FCL
  computes collision and distance: each hand piece against the object's convex collision
  pieces (the asset's convex decomposition, ``ObjectAsset.collision_meshes``;
  :class:`~hoi_envs.metrics.FclBroadPhase`), which decides the pieces that are measured
  (:attr:`EvaluationConfig.fcl_broad_phase`); the SDF grid gives the depth ID and the voxel
  count of IV, with or without that stage the same figures. CR and the contact of the phase
  split stay one SDF lookup of all hand points per frame: choosing their candidates by FCL
  distance (within 5 mm) gives the same CR but costs more than the lookup;
* the phase split: the approach runs up to and including the first frame with hand-object
  contact (a hand vertex within 5 mm), or up to the first frame the record's ``phase``
  reaches GRASP, or up to a given index; the manipulation phase is the rest. IV/ID use
  the last five approach frames and five evenly spaced manipulation frames, GD/FS/CR all
  frames of a phase, TTR the manipulation phase (when the record has wrist targets; with
  their activation frames, all of them count: :func:`~hoi_envs.metrics.targets_reached`);
* grasp success of a physics rollout (a record with the simulation's ``hand_contact``):
  decided from the simulated track itself with
  :func:`~hoi_envs.metrics.grasp.held_grasp_success`, the rule the env and the rollout
  summaries use (lifted off the table and held 0.5 s); ``info.grasp.method`` is
  ``"simulation"``;
* grasp success for kinematic motions (appendix C.1): the last frame with hand-object
  contact is initialised in simulation *without the table*, the PD targets are the frame's
  hinge angles, and for 0.5 s the object must not drop to the ground
  (:func:`~hoi_envs.metrics.grasp_success_from_track`) nor fall by more than
  :data:`~hoi_envs.metrics.grasp_test.GRASP_MAX_DROP`. NOTE: we hold the pelvis in place
  during this test (:attr:`EvaluationConfig.grasp_fix_root`): a kinematic pose that floats
  or penetrates the floor would otherwise fall or be thrown by ground contacts, failing
  the grasp for reasons that are not the grasp's. ``info.grasp.method`` is ``"hold_test"``.

With the user's own SMPL-X model file (``smplx_model``, never shipped), the "vertices" are
the paper's: the SMPL-X mesh posed by linear blend skinning of the record's parameters and
``betas`` (:class:`~smplx_assets.smplx.lbs.SMPLXPoser`). Then GD takes the lowest mesh
vertex, FS the vertices of the ankles and feet, CR / ID the right-hand vertices (largest
skinning weight on the right wrist or a finger), and IV the solid of the right-hand
*mesh*: those vertices with the faces whose three corners are all hand vertices, as a
:class:`~hoi_envs.metrics.MeshShape` (winding-number containment; the submesh is open at the
forearm cut, which the generalised winding number tolerates). The grasp test and TTR stay
on the simulated humanoid (the wrist of TTR is the simulated wrist body). NOTE: cost, on
one core with a synthetic V = 10,475 model: posing ~4.4 ms/frame, the replay ~12 ms/frame,
but the mesh-hand IV ~1.3-2.6 s per evaluated frame with the hand deep in the object
(13-40 cm^3; the winding number runs over every voxel inside the object near the hand), so
10-25 s per motion for its ten IV frames. This is the paper's definition, hence kept.

Gaussian smoothing of the motion (paper section 5.2, appendix D) is optional
(:func:`smooth_record`); report with and without.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Final

import mujoco
import numpy as np
import trimesh

from hoi_envs.metrics import (
    CONTACT_THRESHOLD,
    DEFAULT_DENSITY_PER_M2,
    DEFAULT_RESOLUTION,
    DEFAULT_VOXEL_PITCH,
    EVAL_FRAMES,
    GRASP_HOLD_S,
    FclBroadPhase,
    Interpenetration,
    MeshShape,
    approach_frames,
    foot_skating,
    gaussian_smooth,
    ground_distance,
    interpenetration,
    manipulation_frames,
    mean_interpenetration,
    posed_points,
    sample_geom_surface_points,
    shapes_from_mujoco,
    smooth_axis_angle,
    targets_reached,
)
from hoi_envs.metrics.aggregation import (
    APPROACH_METRICS,
    MANIPULATION_METRICS,
    aggregate,
    nan_metrics,
)
from hoi_envs.metrics.grasp import held_grasp_success
from hoi_envs.metrics.grasp_test import GRASP_MAX_DROP, hold_test
from hoi_envs.metrics.object_sdf import object_sdf
from hoi_envs.metrics.smplx_vertices import SMPLXVertices
from hoi_envs.metrics.surface import body_geoms
from hoi_envs.motion.export import MotionRecord, qpos_from_record
from hoi_envs.task.phase import PHASE_VALUES, Phase
from smplx_assets.humanoid.body import BodySpec, neutral_body
from smplx_assets.humanoid.skeleton import HAND_JOINTS, HUMANOID_JOINTS
from smplx_assets.objects.library import ObjectAsset, load_object
from smplx_assets.scene import SceneConfig, build_scene

FOOT_BODIES: Final[tuple[str, ...]] = ("left_ankle", "left_foot", "right_ankle", "right_foot")
"""Bodies whose surface points are the feet of the foot-skating metric."""


@dataclass(frozen=True)
class EvaluationConfig:
    """Settings of the evaluation protocol.

    Attributes:
        sdf_resolution: Nodes per axis of the object's SDF grid.
        surface_density: Surface points per m^2 on the humanoid's geoms (MANO's density).
        voxel_pitch: Voxel edge (m) of the IV estimate.
        contact_threshold: Hand-object contact distance (m) of CR and the phase split.
        eval_frames: Frames averaged for IV/ID per phase (paper: 5).
        grasp_hold_s: Grasp test duration (s) (paper: 0.5).
        grasp_fix_root: Hold the pelvis in place during the grasp test (see the module
            docstring).
        grasp_max_drop: See :data:`~hoi_envs.metrics.grasp_test.GRASP_MAX_DROP`.
        sample_seed: Seed of the surface samples (same seed, same points).
        fcl_broad_phase: Test each hand piece against the object's convex collision pieces
            with FCL before the SDF grid measures it (:class:`~hoi_envs.metrics.FclBroadPhase`
            with the grid's reach as margin); off, only the AABB and bounding-sphere tests
            pick the pieces. IV and ID are the same either way. On by default: FCL skips the
            voxel work of pieces near, but not touching, the object, at about the cost of
            the cheap tests alone (``benchmarks/metrics_cost.py``).
    """

    sdf_resolution: int = DEFAULT_RESOLUTION
    surface_density: float = DEFAULT_DENSITY_PER_M2
    voxel_pitch: float = DEFAULT_VOXEL_PITCH
    contact_threshold: float = CONTACT_THRESHOLD
    eval_frames: int = EVAL_FRAMES
    grasp_hold_s: float = GRASP_HOLD_S
    grasp_fix_root: bool = True
    grasp_max_drop: float = GRASP_MAX_DROP
    sample_seed: int = 0
    fcl_broad_phase: bool = True


# --------------------------------------------------------------------------- smoothing


def smooth_record(record: MotionRecord, sigma_frames: float) -> MotionRecord:
    """Gaussian-smoothed copy of a motion (paper appendix D); ``sigma_frames = 0`` copies.

    Translations (humanoid and object) are smoothed per coordinate, rotations (global
    orientation, joint rotations, object orientation) as sign-continuous quaternions
    (:func:`~hoi_envs.metrics.smooth_axis_angle`). Phase and targets are unchanged.
    """
    if sigma_frames < 0 or not math.isfinite(sigma_frames):
        raise ValueError(f"sigma_frames must be a finite number >= 0, got {sigma_frames}")
    if sigma_frames == 0:
        return record.replace()
    changes: dict[str, Any] = {
        "transl": gaussian_smooth(record.transl, sigma_frames),
        "global_orient": smooth_axis_angle(record.global_orient, sigma_frames),
        "body_pose": smooth_axis_angle(record.body_pose, sigma_frames),
        "right_hand_pose": smooth_axis_angle(record.right_hand_pose, sigma_frames),
        "left_hand_pose": smooth_axis_angle(record.left_hand_pose, sigma_frames),
    }
    if record.has_object:
        changes["object_transl"] = gaussian_smooth(record.object_transl, sigma_frames)
        changes["object_orient"] = smooth_axis_angle(record.object_orient, sigma_frames)
    return record.replace(**changes)


# --------------------------------------------------------------------------- evaluator


class MotionEvaluator:
    """Evaluates motions with one object (models, samples and SDF are built once).

    Args:
        obj: The processed object of the motions.
        body: Body shape of the humanoid (default: the neutral body). Its ``smplx_pelvis``
            interprets the records' ``transl``.
        config: Protocol settings.
        sdf_cache_dir: Where SDF grids are cached
            (:func:`~hoi_envs.metrics.object_sdf.object_sdf`).
        smplx_model: The user's own SMPL-X ``.npz`` model file (licensed, never shipped).
            When given, GD, FS, CR, IV and ID use the posed SMPL-X mesh of each record's
            parameters and ``betas`` (module docstring); otherwise surface points of the
            simulated humanoid's geoms.

    Attributes:
        broad_phase: The FCL stage of IV / ID (:class:`~hoi_envs.metrics.FclBroadPhase` of
            the object's convex collision pieces), None when
            :attr:`EvaluationConfig.fcl_broad_phase` is off.

    Raises:
        SMPLXModelError: If ``smplx_model`` is given but not a valid SMPL-X model file.
        ValueError: If the FCL stage is on and a convex collision piece of ``obj`` is
            degenerate (flat, fewer than 4 vertices); the message names the object and the
            piece index.
    """

    def __init__(
        self,
        obj: ObjectAsset,
        body: BodySpec | None = None,
        config: EvaluationConfig | None = None,
        sdf_cache_dir: str | Path | None = None,
        smplx_model: str | Path | None = None,
    ) -> None:
        self.obj = obj
        self.body = body or neutral_body()
        self.config = config or EvaluationConfig()
        cfg = self.config
        self.sdf = object_sdf(obj, cfg.sdf_resolution, sdf_cache_dir)
        # NOTE: built before the scenes, so a degenerate collision piece is reported by
        # name and index here rather than by the MuJoCo compiler.
        self.broad_phase = (
            FclBroadPhase.for_sdf(self.sdf, obj.load_collision_meshes(), name=obj.name)
            if cfg.fcl_broad_phase
            else None
        )
        self.model = build_scene(SceneConfig(variant="full", body=self.body, object=obj))
        self.data = mujoco.MjData(self.model)
        self.grasp_model = build_scene(
            SceneConfig(variant="full", body=self.body, object=obj, table=False)
        )
        m = self.model
        density, seed = cfg.surface_density, cfg.sample_seed
        self.body_samples = sample_geom_surface_points(
            m, geom_ids=body_geoms(m, HUMANOID_JOINTS), density_per_m2=density, seed=seed
        )
        self.foot_samples = sample_geom_surface_points(
            m, geom_ids=body_geoms(m, FOOT_BODIES), density_per_m2=density, seed=seed
        )
        self.hand_geoms = body_geoms(m, HAND_JOINTS)
        self.hand_samples = sample_geom_surface_points(
            m, geom_ids=self.hand_geoms, density_per_m2=density, seed=seed
        )
        self._wrist = m.body("right_wrist").id
        self.smplx_model = None if smplx_model is None else Path(smplx_model)
        self.smplx = None if smplx_model is None else SMPLXVertices(smplx_model)

    # ------------------------------------------------------------------ replay
    def replay(self, record: MotionRecord) -> dict[str, np.ndarray]:
        """Per-frame arrays of a kinematic replay.

        Returns:
            ``qpos`` (T, nq), ``lowest_z`` (T,) of the body, ``foot`` (T, Nf, 3),
            ``hand`` (T, Nh, 3) world hand points, ``hand_sdf`` (T, Nh) their signed
            distances to the object, ``wrist`` (T, 3), ``obj_rot`` (T, 3, 3), ``obj_pos``
            (T, 3). With ``smplx_model`` the body, foot and hand points are SMPL-X mesh
            vertices (the hand's in ``smplx.hand_mask`` order).

        Raises:
            ValueError: If the record has no object poses.
        """
        if not record.has_object:
            raise ValueError(
                "the motion has no object poses (object_transl / object_orient); the "
                "hand-object metrics need the object trajectory"
            )
        m, d = self.model, self.data
        qpos = qpos_from_record(record, m, self.body.smplx_pelvis)
        n = len(qpos)
        rot = record.object_rotations()
        pos = record.object_transl
        on_mesh = self.smplx is not None
        if on_mesh:
            lowest, foot, hand = self.smplx.points(record)
        else:
            lowest = np.empty(n)
            foot = np.empty((n, len(self.foot_samples.points_local), 3))
            hand = np.empty((n, len(self.hand_samples.points_local), 3))
        wrist = np.empty((n, 3))
        for t in range(n):
            d.qpos[:] = qpos[t]
            mujoco.mj_kinematics(m, d)
            if not on_mesh:
                lowest[t] = posed_points(m, d, self.body_samples)[:, 2].min()
                foot[t] = posed_points(m, d, self.foot_samples)
                hand[t] = posed_points(m, d, self.hand_samples)
            wrist[t] = d.xpos[self._wrist]
        local = np.einsum("tnj,tji->tni", hand - pos[:, None], rot)  # R^T (p - t)
        hand_sdf = self.sdf(local)
        return {
            "qpos": qpos,
            "lowest_z": lowest,
            "foot": foot,
            "hand": hand,
            "hand_sdf": hand_sdf,
            "wrist": wrist,
            "obj_rot": rot,
            "obj_pos": pos,
        }

    def frame_interpenetration(
        self,
        qpos: np.ndarray,
        hand_points: np.ndarray,
        object_rotation: np.ndarray,
        object_translation: np.ndarray,
    ) -> Interpenetration:
        """IV and ID of one frame, as the protocol measures each evaluated frame.

        Args:
            qpos: ``(nq,)`` state of the evaluation scene (poses the hand geoms).
            hand_points: ``(Nh, 3)`` world hand points of the frame (:meth:`replay`'s
                ``hand``): the vertices of ID, and with ``smplx_model`` the hand mesh.
            object_rotation: ``(3, 3)`` object-to-world rotation.
            object_translation: ``(3,)`` object position.
        """
        if self.smplx is not None:
            mesh = trimesh.Trimesh(hand_points, self.smplx.hand_faces, process=False)
            shapes: Any = MeshShape(mesh)
        else:
            m, d = self.model, self.data
            d.qpos[:] = qpos
            mujoco.mj_kinematics(m, d)
            shapes = shapes_from_mujoco(m, d, self.hand_geoms)
        return interpenetration(
            shapes,
            self.sdf,
            points=hand_points,
            pitch=self.config.voxel_pitch,
            object_rotation=object_rotation,
            object_translation=object_translation,
            broad_phase=self.broad_phase,
        )

    def _interpenetration(self, replay: dict[str, np.ndarray], frames: np.ndarray) -> tuple:
        results = [
            self.frame_interpenetration(
                replay["qpos"][t], replay["hand"][t], replay["obj_rot"][t], replay["obj_pos"][t]
            )
            for t in frames
        ]
        mean = mean_interpenetration(results)
        return mean.volume, mean.depth

    def grasp_test(self, qpos: np.ndarray) -> dict[str, Any]:
        """The physics grasp test (:func:`~hoi_envs.metrics.grasp_test.hold_test`) of one pose.

        Args:
            qpos: ``(nq,)`` state of the evaluation scene (same layout as the table-free
                grasp scene: the table is a mocap body without joints).
        """
        cfg = self.config
        return hold_test(
            self.grasp_model,
            qpos,
            hold_s=cfg.grasp_hold_s,
            fix_root=cfg.grasp_fix_root,
            max_drop=cfg.grasp_max_drop,
        )

    # ------------------------------------------------------------------ phases
    def phase_split(
        self, record: MotionRecord, in_contact: np.ndarray, approach_end: int | None = None
    ) -> int:
        """End (exclusive) of the approach phase; see the module docstring for the rules."""
        n = record.n_frames
        if approach_end is not None:
            if not 1 <= int(approach_end) <= n:
                raise ValueError(f"approach_end must be in [1, {n}], got {approach_end}")
            return int(approach_end)
        if record.phase is not None:
            grasp = PHASE_VALUES[Phase.GRASP] - 0.5 * (PHASE_VALUES[1] - PHASE_VALUES[0])
            hit = np.flatnonzero(record.phase >= grasp)
        else:
            hit = np.flatnonzero(in_contact)
        return n if not hit.size else int(hit[0]) + 1

    def _phase_metrics(
        self,
        record: MotionRecord,
        rep: dict[str, np.ndarray],
        start: int,
        end: int,
        approach: bool,
        info: dict[str, Any] | None = None,
    ) -> dict[str, float]:
        keys = APPROACH_METRICS if approach else MANIPULATION_METRICS
        out = nan_metrics(keys)
        if not approach and record.wrist_targets is not None and len(record.wrist_targets):
            # NOTE: before the early return: a motion that never reached the manipulation
            # phase was still given its targets, and reached none of them (TTR 0).
            if record.wrist_target_frames is not None:
                res = targets_reached(
                    rep["wrist"], record.wrist_targets, record.fps, record.wrist_target_frames
                )
            else:
                res = targets_reached(rep["wrist"][start:end], record.wrist_targets, record.fps)
            out["ttr"] = res.ttr
            if info is not None:
                info["targets_reached"] = {"reached": res.n_success, "given": res.n_targets}
        if end <= start:
            return out
        sl = slice(start, end)
        out["gd"] = ground_distance(rep["lowest_z"][sl]).gd
        if end - start >= 2:
            out["fs"] = foot_skating(rep["foot"][sl], record.fps)
        out["cr"] = float(np.mean(rep["hand_sdf"][sl] <= self.config.contact_threshold))
        k = self.config.eval_frames
        frames = approach_frames(end, k) if approach else manipulation_frames(start, end, k)
        out["iv"], out["id"] = self._interpenetration(rep, frames)
        return out

    def evaluate(
        self,
        record: MotionRecord,
        *,
        approach_end: int | None = None,
        grasp_frame: int | None = None,
        smooth_sigma: float = 0.0,
    ) -> dict[str, Any]:
        """Metrics of one motion per phase.

        Args:
            record: The motion (with object poses).
            approach_end: End (exclusive) of the approach phase; default from the record's
                phase or the first hand-object contact.
            grasp_frame: Frame of the grasp test; default the last frame with contact. Not
                used for a physics rollout's record (one with ``hand_contact``), whose grasp
                success is decided from its simulated track.
            smooth_sigma: Gaussian smoothing (frames) applied first; 0 for none.

        Returns:
            ``{"approach": {gd, fs, iv, id, cr, success}, "manipulation": {gd, fs, iv, id,
            cr, ttr}, "info": {...}}`` in SI units (m, m^3, fractions); NaN where a metric
            is undefined (e.g. an empty manipulation phase, TTR without targets).
        """
        simulated = record.hand_contact is not None and record.has_object
        # NOTE: a simulated grasp is a fact of the simulation: it is decided on the track
        # as simulated, before any smoothing of the motion.
        sim_success = (
            held_grasp_success(
                record.object_transl[:, 2],
                record.hand_contact,
                record.fps,
                on_support=record.on_support,
            )
            if simulated
            else None
        )
        if smooth_sigma:
            record = smooth_record(record, smooth_sigma)
        rep = self.replay(record)
        n = record.n_frames
        contact_frames = rep["hand_sdf"] <= self.config.contact_threshold
        in_contact = contact_frames.any(axis=1)
        split = self.phase_split(record, in_contact, approach_end)
        targets: dict[str, Any] = {}
        approach = self._phase_metrics(record, rep, 0, split, approach=True)
        manipulation = self._phase_metrics(record, rep, split, n, approach=False, info=targets)
        contacts = np.flatnonzero(in_contact)
        if grasp_frame is None and contacts.size and not simulated:
            grasp_frame = int(contacts[-1])
        grasp: dict[str, Any] = {"frame": grasp_frame}
        if simulated:
            grasp.update(method="simulation", success=bool(sim_success))
        elif grasp_frame is None:
            grasp.update(
                method="hold_test", success=False, reason="no hand-object contact in the motion"
            )
        else:
            if not 0 <= int(grasp_frame) < n:
                raise ValueError(f"grasp_frame must be in [0, {n}), got {grasp_frame}")
            grasp.update(method="hold_test", **self.grasp_test(rep["qpos"][int(grasp_frame)]))
        approach["success"] = float(grasp["success"])
        gd_parts = {
            phase: ground_distance(rep["lowest_z"][sl]).as_dict() if sl.stop > sl.start else None
            for phase, sl in (("approach", slice(0, split)), ("manipulation", slice(split, n)))
        }
        info = {
            "object": self.obj.name,
            "n_frames": n,
            "fps": record.fps,
            "smooth_sigma": float(smooth_sigma),
            "approach_frames": [0, split],
            "manipulation_frames": [split, n],
            "first_contact_frame": int(contacts[0]) if contacts.size else None,
            "grasp": grasp,
            **targets,
            "ground_distance": gd_parts,
            "vertices": "smplx_mesh" if self.smplx is not None else "sim_geoms",
            "config": asdict(self.config),
        }
        return {"approach": approach, "manipulation": manipulation, "info": info}


# --------------------------------------------------------------------------- entry points


def _resolve_object(
    record: MotionRecord, obj: ObjectAsset | str | Mapping[str, ObjectAsset] | None
) -> ObjectAsset:
    if isinstance(obj, ObjectAsset):
        return obj
    if isinstance(obj, Mapping):
        if record.object_name not in obj:
            raise ValueError(
                f"no object asset for motion object {record.object_name!r}; have {sorted(obj)}"
            )
        return obj[record.object_name]
    name = obj if obj is not None else record.object_name
    if name is None:
        raise ValueError("the motion names no object; pass obj (an asset or library name)")
    return load_object(name)


def evaluate_many(
    records: Sequence[MotionRecord],
    objects: ObjectAsset | str | Mapping[str, ObjectAsset] | None = None,
    *,
    names: Sequence[str] | None = None,
    body: BodySpec | None = None,
    config: EvaluationConfig | None = None,
    smooth_sigma: float = 0.0,
    approach_ends: Sequence[int | None] | None = None,
    sdf_cache_dir: str | Path | None = None,
    smplx_model: str | Path | None = None,
) -> dict[str, Any]:
    """Evaluates motions and aggregates per object and overall.

    Args:
        records: The motions.
        objects: One asset / name for all motions, a ``{object_name: asset}`` mapping, or
            None to load each record's ``object_name`` from the library.
        names: A name per motion (default ``motion_<i>``).
        body: Humanoid body shape (default neutral).
        config: Protocol settings.
        smooth_sigma: Gaussian smoothing (frames) of every motion; 0 for none.
        approach_ends: Optional approach end per motion.
        sdf_cache_dir: SDF cache directory.
        smplx_model: The user's own SMPL-X model file: evaluate on the posed SMPL-X mesh.

    Returns:
        ``{"per_motion": [{"name", "object", "approach", "manipulation", "info"}],
        "per_object": {name: aggregate}, "overall": aggregate}``.

    Raises:
        ValueError: On no records or mismatched ``names`` / ``approach_ends`` lengths.
    """
    if not records:
        raise ValueError("records must hold at least one motion")
    names = list(names) if names is not None else [f"motion_{i}" for i in range(len(records))]
    ends = list(approach_ends) if approach_ends is not None else [None] * len(records)
    if len(names) != len(records) or len(ends) != len(records):
        raise ValueError(
            f"got {len(records)} records but {len(names)} names and {len(ends)} approach ends"
        )
    evaluators: dict[str, MotionEvaluator] = {}
    per_motion = []
    for name, record, end in zip(names, records, ends):
        asset = _resolve_object(record, objects)
        key = asset.content_hash
        if key not in evaluators:
            evaluators[key] = MotionEvaluator(asset, body, config, sdf_cache_dir, smplx_model)
        res = evaluators[key].evaluate(record, approach_end=end, smooth_sigma=smooth_sigma)
        per_motion.append({"name": name, "object": asset.name, **res})
    by_object: dict[str, list[dict[str, Any]]] = {}
    for r in per_motion:
        by_object.setdefault(r["object"], []).append(r)
    return {
        "per_motion": per_motion,
        "per_object": {k: aggregate(v) for k, v in by_object.items()},
        "overall": aggregate(per_motion),
    }
