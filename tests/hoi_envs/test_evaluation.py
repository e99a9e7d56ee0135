import dataclasses

import mujoco
import numpy as np
import pytest
import trimesh

from hoi_envs.metrics import FclBroadPhase, posed_points, shapes_from_mujoco
from hoi_envs.metrics.aggregation import APPROACH_METRICS, aggregate
from hoi_envs.metrics.interpenetration import measured_pieces
from hoi_envs.metrics.protocol import (
    EvaluationConfig,
    MotionEvaluator,
    evaluate_many,
    smooth_record,
)
from hoi_envs.motion.export import record_from_qpos
from smplx_assets.objects.library import load_object

T = 12
FPS = 30.0


@pytest.fixture(scope="module")
def evaluator(tmp_path_factory):
    cfg = EvaluationConfig(sdf_resolution=24)
    return MotionEvaluator(load_object("box"), config=cfg,
                           sdf_cache_dir=tmp_path_factory.mktemp("sdf"))  # fmt: skip


def _obj_adr(m):
    return m.joint("object_root").qposadr[0]


def _standing(ev, t=T):
    return np.tile(ev.model.qpos0, (t, 1))


def _lowest_geom_z(ev, q):
    """Lowest point of the humanoid's collision geoms, from the geometry (no samples)."""
    m, d = ev.model, mujoco.MjData(ev.model)
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    low = np.inf
    feet = [m.body(n).id for n in ("left_foot", "right_foot", "left_ankle", "right_ankle")]
    for g in np.flatnonzero(np.isin(m.geom_bodyid, feet)):
        rot = d.geom_xmat[g].reshape(3, 3)
        if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
            low = min(low, d.geom_xpos[g][2] - np.abs(rot[2]) @ m.geom_size[g])
    return low


def _record(ev, q, **kw):
    return record_from_qpos(q, ev.model, ev.body.smplx_pelvis, FPS, object_name="box", **kw)


def _hand_in_object(ev, t=T):
    """The box centred on the palm geom in every frame."""
    m, d = ev.model, mujoco.MjData(ev.model)
    q = _standing(ev, t)
    d.qpos[:] = q[0]
    mujoco.mj_kinematics(m, d)
    adr = _obj_adr(m)
    q[:, adr : adr + 3] = d.geom_xpos[m.geom("right_wrist_geom0").id]
    return q


def test_floating_body_gd_3cm_through_pipeline(evaluator):
    q = _standing(evaluator)
    q[:, 2] += 0.03
    res = evaluator.evaluate(_record(evaluator, q))
    expected = _lowest_geom_z(evaluator, q[0])
    assert expected == pytest.approx(0.03, abs=2e-3)  # the standing pose is on the ground
    app = res["approach"]
    assert app["gd"] == pytest.approx(expected, abs=1e-9)
    assert res["info"]["ground_distance"]["approach"]["floating_frames"] == 1.0
    # the object stays on the table, far from the hand: no contact, no penetration
    assert app["cr"] == 0.0 and app["iv"] == 0.0 and app["id"] == 0.0 and app["fs"] == 0.0
    assert app["success"] == 0.0 and res["info"]["grasp"]["frame"] is None
    assert res["info"]["approach_frames"] == [0, T]
    assert all(np.isnan(v) for v in res["manipulation"].values())  # no manipulation phase


def test_penetrating_body_gd(evaluator):
    q = _standing(evaluator)
    q[:, 2] -= 0.02
    res = evaluator.evaluate(_record(evaluator, q))
    assert res["approach"]["gd"] == pytest.approx(-_lowest_geom_z(evaluator, q[0]), abs=1e-9)
    assert res["info"]["ground_distance"]["approach"]["penetration"] > 0.015


def test_hand_in_object_interpenetrates_and_splits_phases(evaluator):
    q = _hand_in_object(evaluator)
    m, d = evaluator.model, mujoco.MjData(evaluator.model)
    d.qpos[:] = q[0]
    mujoco.mj_kinematics(m, d)
    wrist = d.xpos[m.body("right_wrist").id].copy()
    targets = np.array([wrist, wrist + np.array([0.0, 0.0, 1.0])])
    res = evaluator.evaluate(_record(evaluator, q, wrist_targets=targets))
    assert res["info"]["first_contact_frame"] == 0
    assert res["info"]["approach_frames"] == [0, 1]
    for phase in ("approach", "manipulation"):
        assert res[phase]["iv"] > 1e-6, res[phase]  # > 1 cm^3 of palm inside the box
        assert res[phase]["id"] > 0.005 and res[phase]["cr"] > 0.3
    # first target at the wrist: reached; the second 1 m above never within 0.2 s
    assert res["manipulation"]["ttr"] == pytest.approx(0.5)
    assert res["info"]["grasp"]["frame"] == T - 1


def test_explicit_approach_end(evaluator):
    q = _standing(evaluator)
    res = evaluator.evaluate(_record(evaluator, q), approach_end=4)
    assert res["info"]["manipulation_frames"] == [4, T]
    assert res["manipulation"]["gd"] == pytest.approx(res["approach"]["gd"])
    with pytest.raises(ValueError, match="approach_end"):
        evaluator.evaluate(_record(evaluator, q), approach_end=0)


@pytest.mark.parametrize(("speed", "fs"), [(0.5, 1.0), (0.05, 0.0)])
def test_foot_skating_of_sliding_body(evaluator, speed, fs):
    q = _standing(evaluator)
    q[:, 0] += speed * np.arange(T) / FPS
    res = evaluator.evaluate(_record(evaluator, q))
    assert res["approach"]["fs"] == pytest.approx(fs)


def test_smoothing_removes_jitter_skating(evaluator):
    q = _standing(evaluator, 30)
    q[:, 0] += 0.01 * (-1.0) ** np.arange(30)  # 2 cm per frame back and forth = 0.6 m/s
    rec = _record(evaluator, q)
    raw = evaluator.evaluate(rec)
    smooth = evaluator.evaluate(rec, smooth_sigma=2.0)
    assert raw["approach"]["fs"] == 1.0
    assert smooth["approach"]["fs"] == 0.0 and smooth["info"]["smooth_sigma"] == 2.0
    s = smooth_record(rec, 2.0)
    assert np.abs(s.transl[5:-5, 0] - s.transl[5:-5, 0].mean()).max() < 1e-3
    np.testing.assert_allclose(smooth_record(rec, 0.0).transl, rec.transl)


def test_grasp_test_resting_on_hand_holds_and_free_object_drops(evaluator):
    m, d = evaluator.model, mujoco.MjData(evaluator.model)
    mujoco.mj_kinematics(m, d)
    g = m.geom("right_wrist_geom0").id
    top = d.geom_xpos[g][2] + np.abs(d.geom_xmat[g].reshape(3, 3))[2] @ m.geom_size[g]
    q = m.qpos0.copy()
    adr = _obj_adr(m)
    q[adr : adr + 3] = [*d.geom_xpos[g][:2], top - evaluator.obj.bounds[0][2] + 0.001]
    q[adr + 3 : adr + 7] = [1, 0, 0, 0]
    held = evaluator.grasp_test(q)
    assert held["success"] and held["drop"] < 0.03 and not held["unstable"]
    q[adr + 1] += 0.15  # beside the hand: it falls
    free = evaluator.grasp_test(q)
    assert not free["success"] and free["drop"] > 1.0
    assert free["off_ground"]  # still in the air after 0.5 s: the paper's test alone passes


def test_motion_without_object_is_rejected(evaluator):
    rec = _record(evaluator, _standing(evaluator)).replace(object_transl=None, object_orient=None)
    with pytest.raises(ValueError, match="no object poses"):
        evaluator.evaluate(rec)


def test_evaluate_many_aggregates(evaluator, tmp_path):
    a = _record(evaluator, _standing(evaluator))
    q = _standing(evaluator)
    q[:, 2] += 0.03
    b = _record(evaluator, q)
    out = evaluate_many([a, b], evaluator.obj, names=["a", "b"],
                        config=evaluator.config, sdf_cache_dir=tmp_path)  # fmt: skip
    gds = [r["approach"]["gd"] for r in out["per_motion"]]
    assert out["overall"]["approach"]["gd"] == pytest.approx(np.mean(gds))
    assert out["per_object"]["box"]["n_motions"] == 2 and out["overall"]["n_motions"] == 2
    assert np.isnan(out["overall"]["manipulation"]["ttr"])
    agg = aggregate(out["per_motion"])
    assert set(agg["approach"]) == set(APPROACH_METRICS)
    with pytest.raises(ValueError, match="names"):
        evaluate_many([a], evaluator.obj, names=["x", "y"])


# --------------------------------------------------------------------------- FCL stage


@pytest.fixture(scope="module")
def mug_pair(tmp_path_factory):
    """Default evaluators of the procedural mug (14 convex pieces) with and without FCL.

    NOTE: the default grid (48^3, ~2 s to build): a coarser grid's reach (one cell diagonal,
    10 mm at 24^3) leaves the FCL stage nothing to reject near these fingers.
    """
    obj, cache = load_object("mug_procedural"), tmp_path_factory.mktemp("sdf_mug")
    on = MotionEvaluator(obj, sdf_cache_dir=cache)
    off_cfg = EvaluationConfig(fcl_broad_phase=False)
    return on, MotionEvaluator(obj, config=off_cfg, sdf_cache_dir=cache)


def _hand_points(ev, q):
    d = mujoco.MjData(ev.model)
    d.qpos[:] = q
    mujoco.mj_kinematics(ev.model, d)
    return posed_points(ev.model, d, ev.hand_samples)


def _object_at_gap(ev, q, quat, direction, gap):
    """``q`` with the object at orientation ``quat``, moved along ``direction`` from the hand
    until the closest hand point is ``gap`` from it (negative: inside), by bisection;
    ``gap=None``: the object's centre at the hand's centre."""
    pts = _hand_points(ev, q)
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, quat)
    rot = rot.reshape(3, 3)
    centre = pts.mean(axis=0) - rot @ (0.5 * (ev.obj.bounds[0] + ev.obj.bounds[1]))
    lo, hi = 0.0, 0.0 if gap is None else 0.5
    for _ in range(40 if gap is not None else 0):
        s = 0.5 * (lo + hi)
        inside = ev.sdf.query_world(pts, rot, centre + s * direction).min() < gap
        lo, hi = (s, hi) if inside else (lo, s)
    out = q.copy()
    adr = _obj_adr(ev.model)
    out[adr : adr + 3] = centre + hi * direction
    out[adr + 3 : adr + 7] = quat
    return out


def test_fcl_stage_leaves_iv_id_cr_unchanged(mug_pair, rng):
    on, off = mug_pair
    assert isinstance(on.broad_phase, FclBroadPhase) and off.broad_phase is None
    assert len(on.broad_phase.pieces) == len(on.obj.collision_meshes) == 14
    m = on.model
    names = ("index", "middle", "ring", "pinky")
    fingers = [j for j in range(m.njnt) if m.joint(j).name.startswith("right_")
               and any(f in m.joint(j).name for f in names)]  # fmt: skip
    # Approach (frames 0-4) far to touching, manipulation (5-9) deep, in contact and near;
    # the object at a random orientation, so that its AABB is loose.
    gaps = [0.08, 0.009, 0.007, -0.001, -0.003, None, -0.002, 0.008, 0.011, None]
    q = _standing(on, len(gaps))
    for t, gap in enumerate(gaps):
        for j in fingers:
            q[t, m.jnt_qposadr[j]] = np.clip(rng.uniform(0.0, 1.2), *m.jnt_range[j])
        quat, direction = rng.normal(size=4), rng.normal(size=3)
        quat, direction = quat / np.linalg.norm(quat), direction / np.linalg.norm(direction)
        q[t] = _object_at_gap(on, q[t], quat, direction, gap)
    rec = record_from_qpos(q, m, on.body.smplx_pelvis, FPS, object_name="mug_procedural")
    with_fcl, without = on.evaluate(rec, approach_end=5), off.evaluate(rec, approach_end=5)
    for phase in ("approach", "manipulation"):
        for key in ("iv", "id", "cr"):
            assert with_fcl[phase][key] == without[phase][key], (phase, key)
        assert with_fcl[phase]["iv"] > 0.0 and with_fcl[phase]["cr"] > 0.0
    rejected = 0
    d = mujoco.MjData(m)
    for t, (obj_rot, obj_pos) in enumerate(zip(rec.object_rotations(), rec.object_transl)):
        d.qpos[:] = q[t]
        mujoco.mj_kinematics(m, d)
        shapes = shapes_from_mujoco(m, d, on.hand_geoms)
        pose = {"object_rotation": obj_rot, "object_translation": obj_pos}
        kept = measured_pieces(shapes, on.sdf, broad_phase=on.broad_phase, **pose)
        rejected += len(measured_pieces(shapes, on.sdf, **pose)) - len(kept)
    assert rejected > 0  # the FCL stage dropped pieces the cheap tests kept


def test_degenerate_collision_piece_names_object_and_piece(tmp_path):
    box = load_object("box")
    flat = tmp_path / "flat.obj"
    square = [[0, 0, 0], [0.05, 0, 0], [0, 0.05, 0], [0.05, 0.05, 0]]
    trimesh.Trimesh(square, [[0, 1, 2], [1, 3, 2]], process=False).export(flat)
    bad = dataclasses.replace(box, collision_meshes=(box.collision_meshes[0], flat))
    cfg = EvaluationConfig(sdf_resolution=24)
    with pytest.raises(ValueError, match="object 'box': convex collision piece 1 is flat"):
        MotionEvaluator(bad, config=cfg, sdf_cache_dir=tmp_path)
