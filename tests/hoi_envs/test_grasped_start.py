"""Grasped starts of FullBodyGrasp-v0: the object in the hand at the reference."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from hoi_agents.training.pretrained import PRETRAINED_DIR
from hoi_envs.envs import grasped_start as gs
from hoi_envs.envs.full_body_grasp import OBJECT_TABLE_GAP, FullBodyGraspEnv
from hoi_envs.envs.grasped_start import lowest_point, object_pose_in_hand, tilt
from hoi_envs.util.rotations import axis_angle_to_matrix, rot_z
from smplx_assets.humanoid.skeleton import HAND_JOINTS
from smplx_assets.scene import TABLE_HALF_SIZE, TABLE_HEIGHT

# NOTE: fixed box references (those the shipped hand-object policy carries, whose reach
# stance keeps the box within the tilt limit), so these mechanics tests do not depend on
# what the synthesiser finds today.
BOX_REFERENCES = PRETRAINED_DIR / "hoi_cpu" / "references" / "box.npz"


@pytest.fixture(scope="module")
def env():
    e = FullBodyGraspEnv(object_name="box", stage=2, init_distance=(0.3, 0.45),
                         grasp_start=1.0, pd_reference="standing",
                         grasp_references=BOX_REFERENCES)  # fmt: skip
    yield e
    e.close()


def _table(env: FullBodyGraspEnv) -> np.ndarray:
    """The table's mocap position (a view: writing it moves the table)."""
    return env.data.mocap_pos[env.model.body("table").mocapid[0]]


def _grasped_seed(e: FullBodyGraspEnv) -> int:
    for seed in range(20):
        e.reset(seed=seed)
        if e.grasped_start:
            return seed
    raise AssertionError("no grasped start in 20 resets")


def test_constants_are_pinned():
    assert gs.GRASPED_MIN_CONTACTS == 2
    assert gs.GRASPED_MAX_TILT == pytest.approx(math.radians(45.0))


def test_object_pose_in_hand_puts_the_reference_wrist_at_the_given_wrist(env):
    ref = env.references[0]
    rng = np.random.default_rng(0)
    wrist_rot = axis_angle_to_matrix(rng.normal(size=3))
    wrist_pos = rng.normal(size=3)
    pos, rot = object_pose_in_hand(wrist_pos, wrist_rot, ref)
    np.testing.assert_allclose(pos + rot @ ref.wrist_pos_obj, wrist_pos, atol=1e-12)
    np.testing.assert_allclose(rot @ ref.wrist_rot_obj, wrist_rot, atol=1e-12)
    np.testing.assert_allclose(rot.T @ rot, np.eye(3), atol=1e-12)


def test_lowest_point_and_tilt_analytic():
    cube = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    assert lowest_point(cube, np.array([0.0, 0.0, 5.0]), np.eye(3)) == pytest.approx(4.0)
    # A cube turned 45 deg about x stands on an edge: lowest point sqrt(2) below its centre.
    r = axis_angle_to_matrix(np.array([math.pi / 4, 0.0, 0.0]))
    assert lowest_point(cube, np.zeros(3), r) == pytest.approx(-math.sqrt(2.0))
    assert tilt(rot_z(1.3)) == pytest.approx(0.0, abs=1e-7)
    assert tilt(r) == pytest.approx(math.pi / 4)
    assert tilt(axis_angle_to_matrix(np.array([0.0, math.pi, 0.0]))) == pytest.approx(math.pi)


def test_grasped_start_holds_the_reference_in_the_hand_on_the_table(env):
    _grasped_seed(env)
    m, d = env.model, env.data
    ref = env.references[env.ref_index]
    ob = m.body("object").id
    # Every hand joint sits at the reference in the object's frame (wrist pose + hinges).
    hand = [m.body(j).id for j in HAND_JOINTS]
    local = (d.xpos[hand] - d.xpos[ob]) @ d.xmat[ob].reshape(3, 3)
    np.testing.assert_allclose(local, ref.joint_pos_obj, atol=1e-6)
    assert int(np.count_nonzero(env.hand_object_contacts())) >= gs.GRASPED_MIN_CONTACTS
    rot = d.xmat[ob].reshape(3, 3)
    assert tilt(rot) <= gs.GRASPED_MAX_TILT
    # The table top meets the object's lowest point.
    top = _table(env)[2] + TABLE_HALF_SIZE[2]
    hull = env.object_asset.load_mesh().convex_hull.vertices  # bounds the object from below
    assert top == pytest.approx(lowest_point(hull, d.xpos[ob], rot) - OBJECT_TABLE_GAP,
                                abs=1e-9)  # fmt: skip
    assert not env.object_dropped()
    # The fingers' PD targets are the reference's hinges.
    np.testing.assert_allclose(d.ctrl[env.finger_actuators], env.reference_finger_hinges,
                               atol=1e-12)  # fmt: skip


def test_grasped_object_stays_in_the_hand_without_the_table(env):
    """Physics: PD targets at the start pose and the reference hinges hold the object."""
    _grasped_seed(env)
    m, d = env.model, env.data
    w, ob = m.body("right_wrist").id, m.body("object").id
    _table(env)[2] -= 5.0
    rel0 = d.xmat[w].reshape(3, 3).T @ (d.xpos[ob] - d.xpos[w])
    for _ in range(60):  # 0.5 s
        mujoco.mj_step(m, d)
    rel = d.xmat[w].reshape(3, 3).T @ (d.xpos[ob] - d.xpos[w])
    assert np.linalg.norm(rel - rel0) < 0.02
    assert env.hand_object_contacts().any()


def test_hand_object_contacts_are_the_contact_lists_hand_object_pairs(env):
    """The hand bodies in a hand-object pair of MuJoCo's contact list, and no other."""
    m, d = env.model, env.data
    hand = {m.body(j).id: k for k, j in enumerate(HAND_JOINTS)}
    obj = m.body("object").id
    seen = other = 0
    _grasped_seed(env)
    for _ in range(10):
        want = np.zeros(len(HAND_JOINTS), dtype=bool)
        for g1, g2 in d.contact.geom[: d.ncon]:
            b1, b2 = m.geom_bodyid[g1], m.geom_bodyid[g2]
            for b, partner in ((b1, b2), (b2, b1)):
                if b in hand and partner == obj:
                    want[hand[b]] = True
            other += int(b1 not in hand and b2 not in hand)
        np.testing.assert_array_equal(env.hand_object_contacts(), want)
        seen += int(want.sum())
        env.step(np.zeros(env.model.nu))
    assert seen > 0 and other > 0  # hand-object contacts and others (feet, table) were there


def test_rejected_grasped_start_falls_back_to_the_plain_start(monkeypatch):
    monkeypatch.setattr("hoi_envs.envs.full_body_grasp.GRASPED_MAX_TILT", -1.0)
    e = FullBodyGraspEnv(object_name="box", stage=2, init_distance=(0.3, 0.45),
                         grasp_start=1.0, noise=False)  # fmt: skip
    try:
        e.reset(seed=0)
        assert not e.grasped_start
        d = e.data
        assert _table(e)[2] + TABLE_HALF_SIZE[2] == pytest.approx(TABLE_HEIGHT)
        obj_qpos = int(e.model.joint("object_root").qposadr[0])
        humanoid = slice(0, obj_qpos)
        np.testing.assert_allclose(d.qpos[humanoid], e.standing_qpos()[humanoid])
        bottom = float(e.object_asset.bounds[0][2])  # the object's lowest point, object frame
        assert d.qpos[obj_qpos + 2] == pytest.approx(TABLE_HEIGHT - bottom + OBJECT_TABLE_GAP)
    finally:
        e.close()


def test_grasp_start_zero_changes_nothing():
    kw = {"object_name": "box", "stage": 2, "init_distance": (0.3, 0.45), "reach_start": 0.5}
    a, b = FullBodyGraspEnv(**kw), FullBodyGraspEnv(**kw, grasp_start=0.0)
    try:
        for seed in range(3):
            oa, _ = a.reset(seed=seed)
            ob, _ = b.reset(seed=seed)
            np.testing.assert_array_equal(oa, ob)
            assert not b.grasped_start
    finally:
        a.close()
        b.close()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"grasp_start": -0.1}, "grasp_start must be a probability"),
        ({"grasp_start": 1.5}, "grasp_start must be a probability"),
        ({"grasp_start": 0.5, "init": "tpose"}, "grasp_start needs init='standing'"),
        ({"grasp_start": 0.6, "reach_start": 0.5}, "sum"),
    ],
)
def test_bad_grasp_start_is_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        FullBodyGraspEnv(object_name="box", **kwargs)
