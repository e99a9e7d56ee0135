"""Grasp-reference synthesis: holding grasps for the default objects, verified by an
independent replay in the standard hand scene; cache, file format and errors."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
import trimesh

from hoi_envs.grasp import cache as gc
from hoi_envs.grasp import reference as gr
from hoi_envs.grasp import synthesis as gs
from hoi_envs.grasp.hand_sim import MAX_SLIP_M
from smplx_assets.humanoid.body import neutral_body
from smplx_assets.humanoid.mjcf import compile_model
from smplx_assets.humanoid.skeleton import HAND_JOINTS
from smplx_assets.objects.library import load_object
from smplx_assets.scene import SceneConfig, scene_mjcf

OBJECTS = ("box", "cylinder", "sphere", "mug")
N_DIRECTIONS = 5  # few directions keep the test lean; the defaults search more


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("grasps")


@pytest.fixture(scope="module")
def grasps(cache_dir):
    return {
        name: gc.load_grasps(name, n_directions=N_DIRECTIONS, n_keep=2, cache_dir=cache_dir)
        for name in OBJECTS
    }


def _quat(R: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R).ravel())
    return q


def replay_drop(ref: gr.GraspReference, seconds: float = 0.5, obj=None) -> float:
    """Re-create ``ref`` in the standard hand scene (its own code, not the synthesiser's):
    the object upright at its spawn pose, the fixed hand mount moved so that the wrist has
    the reference pose relative to the object, PD targets = hand_qpos, gravity on, no table.
    Returns the object's height drop (m). ``obj``: the asset (default: the library object
    of the reference's name)."""
    obj = obj if obj is not None else load_object(ref.object_name)
    model = compile_model(
        scene_mjcf(SceneConfig(variant="hand", object=obj, table=False, floor=False))
    )
    data = mujoco.MjData(model)
    mount = model.body("hand_mount").id
    adr = model.jnt_qposadr[model.actuator_trnid[:, 0]]
    # Wrist pose relative to the mount for these hinge angles.
    model.body_pos[mount] = 0.0
    model.body_quat[mount] = (1.0, 0.0, 0.0, 0.0)
    data.qpos[adr] = ref.hand_qpos
    mujoco.mj_kinematics(model, data)
    wrist = model.body("right_wrist").id
    p_wm, R_wm = data.xpos[wrist].copy(), data.xmat[wrist].reshape(3, 3).copy()
    obj_adr = model.jnt_qposadr[model.joint("object_root").id]
    p_obj = data.qpos[obj_adr : obj_adr + 3].copy()
    assert np.allclose(data.qpos[obj_adr + 3 : obj_adr + 7], (1, 0, 0, 0))
    R_w = ref.wrist_rot_obj
    p_w = p_obj + ref.wrist_pos_obj
    R_m = R_w @ R_wm.T
    model.body_pos[mount] = p_w - R_m @ p_wm
    model.body_quat[mount] = _quat(R_m)
    data.ctrl[:] = ref.hand_qpos
    mujoco.mj_forward(model, data)
    assert np.allclose(data.xpos[wrist], p_w, atol=1e-9)
    z0 = data.xpos[model.body("object").id][2]
    for _ in range(round(seconds / model.opt.timestep)):
        mujoco.mj_step(model, data)
    return float(z0 - data.xpos[model.body("object").id][2])


def test_paper_constant():
    assert gs.GRASP_HOLD_S == 0.5  # paper: held for at least 0.5 s


@pytest.mark.parametrize("name", OBJECTS)
def test_holding_grasp_found_and_replays(grasps, name):
    refs = grasps[name]
    assert 1 <= len(refs) <= 2
    # Wrists that start above the support first, then by score.
    bottom = load_object(name).bounds[0][2]
    key = [(r.wrist_pos_obj[2] - bottom < gs.START_CLEARANCE_M, -r.score) for r in refs]
    assert key == sorted(key)
    thumb = [HAND_JOINTS.index(f"right_thumb{k}") for k in (1, 2, 3)]
    for ref in refs:
        assert ref.object_name == name
        c = ref.target_contacts
        assert c.dtype == bool and c.sum() >= 2
        assert c[0] or c[thumb].any()
        assert replay_drop(ref) < 0.03
        # The stored joint positions agree with the wrist pose.
        assert np.allclose(ref.joint_pos_obj[0], ref.wrist_pos_obj)
        np.testing.assert_allclose(ref.wrist_rot_obj @ ref.wrist_rot_obj.T, np.eye(3), atol=1e-9)
        np.testing.assert_allclose(ref.object_pose, [0, 0, 0, 1, 0, 0, 0])


@pytest.fixture(scope="module")
def tall_box(tmp_path_factory):
    path = tmp_path_factory.mktemp("objects") / "tall_box.stl"
    trimesh.creation.box(extents=(0.06, 0.05, 0.16)).export(path)
    return load_object(path)


@pytest.mark.parametrize("name", ["cylinder", "tall_box"])
def test_table_clear_grasps_hold_against_gravity(name, tall_box):
    """Upright objects with vertical sides get side grasps with thumb opposition that keep
    the wrist above the table and hold the object for 0.5 s in an independent replay."""
    from hoi_envs.envs.full_body_grasp import REFERENCE_NOISE, wrist_table_clearance

    obj = tall_box if name == "tall_box" else load_object(name)
    refs = gc.load_grasps(obj)  # the defaults FullBodyGrasp-v0 uses (shared cache)
    clear = [r for r in refs if r.table_clear]
    assert clear and refs[0].table_clear
    thumb = [HAND_JOINTS.index(f"right_thumb{k}") for k in (1, 2, 3)]
    for ref in clear:
        assert ref.approach.startswith("table_")
        assert wrist_table_clearance(ref, obj.bounds[0][2]) > REFERENCE_NOISE
        assert ref.target_contacts[thumb].any()  # the thumb opposes the fingers
        assert replay_drop(ref, obj=obj) < MAX_SLIP_M


def test_tripod_targets_meet_and_open():
    """The tripod's closing targets bring the thumb tip onto the index tip; its pre-shape
    holds them PINCH_APERTURE_M apart about the same point."""
    from hoi_envs.grasp import grips
    from hoi_envs.grasp.hand_sim import synthesis_model
    from smplx_assets.humanoid.skeleton import FINGERTIPS

    sim = synthesis_model(load_object("sphere"), neutral_body())
    tripod = next(g for g in sim.grips if g.name == "tripod")
    m, d = sim.model, mujoco.MjData(sim.model)
    thumb, index = (FINGERTIPS.index(f"right_{f}_tip") for f in ("thumb", "index"))

    def tips(ctrl):
        d.qpos[sim.act_qpos] = ctrl
        mujoco.mj_kinematics(m, d)
        return d.site_xpos[sim.tip_sites[thumb]].copy(), d.site_xpos[sim.tip_sites[index]].copy()

    t, i = tips(tripod.closed_ctrl)
    assert np.linalg.norm(t - i) < 0.005
    t_o, i_o = tips(tripod.open_ctrl)
    assert abs(np.linalg.norm(t_o - i_o) - grips.PINCH_APERTURE_M) < 0.01
    assert np.linalg.norm((t_o + i_o) / 2 - (t + i) / 2) < 0.01
    lo, hi = m.actuator_ctrlrange.T
    for ctrl in (tripod.open_ctrl, tripod.closed_ctrl):
        assert np.all((ctrl >= lo - 1e-9) & (ctrl <= hi + 1e-9))


def test_axis_angle_matches_hinges(grasps):
    from hoi_envs.util.rotations import axis_angle_to_matrix, euler_xyz_to_matrix

    ref = grasps["sphere"][0]
    np.testing.assert_allclose(
        axis_angle_to_matrix(ref.hand_pose_aa[0]), ref.wrist_rot_obj, atol=1e-9
    )
    q = ref.hand_qpos.reshape(16, 3)
    for k in range(1, 16):
        R = euler_xyz_to_matrix(*q[k])
        np.testing.assert_allclose(axis_angle_to_matrix(ref.hand_pose_aa[k]), R, atol=1e-9)


def test_cache_hit_does_not_simulate(grasps, cache_dir, monkeypatch):
    def boom(*args, **kwargs):
        raise AssertionError("simulated although cached")

    monkeypatch.setattr(gs, "_simulate", boom)
    again = gc.load_grasps("box", n_directions=N_DIRECTIONS, n_keep=2, cache_dir=cache_dir)
    assert len(again) == len(grasps["box"])
    for a, b in zip(again, grasps["box"]):
        np.testing.assert_array_equal(a.hand_qpos, b.hand_qpos)
        assert a.approach == b.approach and a.table_clear == b.table_clear
    # A different parameter is a different key: it would simulate.
    with pytest.raises(AssertionError, match="simulated"):
        gc.load_grasps("box", n_directions=N_DIRECTIONS, n_keep=2, seed=1, cache_dir=cache_dir)
    assert not list(cache_dir.glob("*.tmp*"))


def test_cache_key_depends_on_object_and_params():
    box, sphere = load_object("box"), load_object("sphere")
    body = neutral_body()
    k = gc.cache_key(box, body, 4, 12, 0, 0.5)
    assert k == gc.cache_key(box, body, 4, 12, 0, 0.5)
    assert k != gc.cache_key(sphere, body, 4, 12, 0, 0.5)
    assert k != gc.cache_key(box, body, 4, 12, 0, 0.6)
    assert k != gc.cache_key(box, neutral_body(1.8), 4, 12, 0, 0.5)


def test_npz_round_trip(grasps, tmp_path):
    ref = grasps["mug"][0]
    path = tmp_path / "ref.npz"
    ref.to_npz(path)
    back = gr.GraspReference.from_npz(path)
    for name in gr._ARRAY_FIELDS:
        np.testing.assert_array_equal(getattr(back, name), getattr(ref, name))
    assert (back.object_name, back.score, back.approach, back.table_clear) == (
        ref.object_name, ref.score, ref.approach, ref.table_clear)  # fmt: skip
    both = tmp_path / "both.npz"
    gr.save_references(both, grasps["box"])
    assert len(gr.load_references(both)) == len(grasps["box"])


def test_malformed_files(grasps, tmp_path):
    ref = grasps["sphere"][0]
    good = tmp_path / "good.npz"
    ref.to_npz(good)
    data = dict(np.load(good))

    def write(name, **changes):
        d = {k: v for k, v in data.items() if changes.get(k, 0) is not None}
        d.update({k: v for k, v in changes.items() if v is not None})
        p = tmp_path / name
        np.savez(p, **d)
        return p

    p = write("missing.npz", hand_qpos=None)
    with pytest.raises(ValueError, match=r"missing\.npz.*'hand_qpos'"):
        gr.GraspReference.from_npz(p)
    p = write("shape.npz", wrist_rot_obj=np.zeros((1, 3, 4)))
    with pytest.raises(ValueError, match=r"shape\.npz.*'wrist_rot_obj'"):
        gr.GraspReference.from_npz(p)
    p = write("version.npz", format_version=np.array(99))
    with pytest.raises(ValueError, match=r"version\.npz.*'format_version'"):
        gr.GraspReference.from_npz(p)
    p = write("nan.npz", wrist_pos_obj=np.full((1, 3), np.nan))
    with pytest.raises(ValueError, match=r"nan\.npz.*wrist_pos_obj"):
        gr.GraspReference.from_npz(p)
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip file")
    with pytest.raises(ValueError, match=r"junk\.npz"):
        gr.GraspReference.from_npz(junk)


def test_bad_arguments():
    with pytest.raises(ValueError, match="n_keep"):
        gs.synthesize_grasps("box", n_keep=0)
    with pytest.raises(ValueError, match="hold_s"):
        gs.synthesize_grasps("box", hold_s=math.nan)
    with pytest.raises(TypeError, match="ObjectAsset"):
        gs.synthesize_grasps(3.0)


def test_failure_names_object_and_count(monkeypatch):
    monkeypatch.setattr(gs, "run_candidate", lambda *a, **k: "dropped (closing targets)")
    with pytest.raises(gs.GraspSynthesisError, match=r"'sphere'.*\d+ candidates tried"):
        gs.synthesize_grasps("sphere", n_directions=2)


def test_approach_directions():
    dirs = gs.approach_directions(7, seed=3)
    assert len(dirs) == 7
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=1), 1.0)
    np.testing.assert_allclose(dirs[0], (0, 0, 1))
    assert min(d[2] for d in dirs) > 0  # upper hemisphere for table-clear grasps
    lower = gs.approach_directions(7, seed=3, lower=True)
    np.testing.assert_allclose(lower[1], (0, 0, -1))
    again = gs.approach_directions(7, seed=3)
    np.testing.assert_array_equal(np.array(dirs), np.array(again))
