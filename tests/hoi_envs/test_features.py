"""Feature functions: hand-built chains, invariances, layouts and error paths."""

from __future__ import annotations

import numpy as np
import pytest

from hoi_envs.task import features as ft
from hoi_envs.util.rotations import (
    axis_angle_to_matrix,
    euler_xyz_to_matrix,
    matrix_to_rot6d,
    quat_to_matrix,
    rot_x,
    rot_y,
    rot_z,
)
from smplx_assets.humanoid.skeleton import HAND_JOINTS, HUMANOID_JOINTS, KEY_BODY_JOINTS

J = HUMANOID_JOINTS.index
H = HAND_JOINTS.index
ID6 = np.array([1.0, 0, 0, 0, 1.0, 0])


def block(structure, x, name):
    """Slice block ``name`` out of features ``x`` by the published structure."""
    start = 0
    for key, size in structure.items():
        if key == name:
            return x[..., start : start + size]
        start += size
    raise KeyError(name)


def random_rots(rng, shape):
    q = rng.normal(size=(*shape, 4))
    return quat_to_matrix(q)


def random_state(rng, n=37, batch=()):
    return (
        rng.normal(size=(*batch, n, 3)),
        random_rots(rng, (*batch, n)),
        rng.normal(size=(*batch, n, 3)),
        rng.normal(size=(*batch, n, 3)),
    )


def yaw_move(state, yaw, shift):
    """Rotate the whole state about world z by ``yaw`` and translate by ``shift``."""
    Y = rot_z(yaw)
    pos, rot, lin, ang = state
    return pos @ Y.T + shift, Y @ rot, lin @ Y.T, ang @ Y.T


def test_sizes_are_pinned():
    assert ft.feature_sizes() == {
        "hand": 192,
        "hand_disc": 159,
        "body": 319,
        "body_disc": 229,
        "object": 15,
        "hoi": 238,
    }
    assert ft.HAND_FEATURES_SIZE == 16 * 6 + 16 * 3 + 16 * 3
    assert ft.BODY_DISC_FEATURES_SIZE == 21 * 6 + 21 * 3 + 10 * 3 + 1 + 3 + 6


def test_index_tables():
    assert ft.N_CONTACT_BODIES == 39
    assert ft.CONTACT_BODIES[:37] == HUMANOID_JOINTS
    assert (ft.CONTACT_OBJECT_INDEX, ft.CONTACT_TABLE_INDEX) == (37, 38)
    assert [HUMANOID_JOINTS[i] for i in ft.CONTACT_HAND_INDICES] == list(HAND_JOINTS)
    assert HUMANOID_JOINTS[ft.WRIST_PARENT_INDEX] == "right_elbow"
    assert [HUMANOID_JOINTS[i] for i in ft.KEY_BODY_INDICES] == list(KEY_BODY_JOINTS)
    assert HAND_JOINTS[ft.HAND_FINGER_PARENTS[H("right_index2") - 1]] == "right_index1"
    assert HAND_JOINTS[ft.HAND_FINGER_PARENTS[H("right_thumb1") - 1]] == "right_wrist"
    assert HUMANOID_JOINTS[ft.BODY_NONROOT_PARENTS[J("spine2") - 1]] == "spine1"


def body_chain():
    """Pelvis -> spine1 -> spine2 with known poses; every other joint sits at the pelvis."""
    pos = np.tile([1.0, 2.0, 0.9], (37, 1))
    rot = np.tile(rot_z(np.pi / 2), (37, 1, 1))
    lin = np.zeros((37, 3))
    ang = np.zeros((37, 3))
    rot[J("spine1")] = rot_z(np.pi / 2) @ rot_x(np.pi / 6)
    rot[J("spine2")] = rot[J("spine1")] @ rot_y(np.pi / 4)
    pos[J("spine1")] = [1.1, 2.0, 0.9]  # 0.1 m along world x
    pos[J("spine2")] = [1.1, 2.0, 1.2]  # then 0.3 m up
    pos[J("left_knee")] = [1.0, 1.5, 0.5]
    lin[0] = [1.0, 0.0, 0.0]
    lin[J("spine2")] = [0.0, 2.0, 0.0]
    ang[J("spine1")] = [0.0, 0.0, 3.0]
    ang[J("spine2")] = [0.0, 0.0, 5.0]
    return pos, rot, lin, ang


def test_body_features_of_a_chain():
    x = ft.body_features(*body_chain())
    S = ft.BODY_FEATURES_STRUCTURE
    assert x.shape == (319,)
    c, s = np.cos(np.pi / 6), np.sin(np.pi / 6)
    theta = block(S, x, "body_rot").reshape(21, 6)
    # heading = 90 deg, so spine1 relative to the heading frame is Rx(30 deg)
    np.testing.assert_allclose(theta[J("spine1") - 1], [1, 0, 0, 0, c, s], atol=1e-15)
    np.testing.assert_allclose(theta[J("left_hip") - 1], ID6, atol=1e-15)
    pos = block(S, x, "body_pos").reshape(21, 3)
    np.testing.assert_allclose(pos[J("spine1") - 1], [0.0, -0.1, 0.0], atol=1e-15)
    np.testing.assert_allclose(pos[J("spine2") - 1], [0.0, -0.1, 0.3], atol=1e-15)
    np.testing.assert_allclose(pos[J("left_knee") - 1], [-0.5, 0.0, -0.4], atol=1e-15)
    vel = block(S, x, "body_linvel").reshape(21, 3)
    np.testing.assert_allclose(vel[J("spine2") - 1], [2.0, 0.0, 0.0], atol=1e-15)
    angv = block(S, x, "body_angvel").reshape(21, 3)
    np.testing.assert_allclose(angv[J("spine1") - 1], [0.0, 0.0, 3.0], atol=1e-15)
    assert block(S, x, "root_height") == pytest.approx([0.9])
    np.testing.assert_allclose(block(S, x, "root_linvel"), [0.0, -1.0, 0.0], atol=1e-15)


def test_body_disc_features_of_a_chain():
    x = ft.body_disc_features(*body_chain())
    S = ft.BODY_DISC_FEATURES_STRUCTURE
    assert x.shape == (229,)
    local = block(S, x, "body_local_rot").reshape(21, 6)
    c, s = np.cos(np.pi / 6), np.sin(np.pi / 6)
    r = np.sqrt(0.5)
    np.testing.assert_allclose(local[J("spine1") - 1], [1, 0, 0, 0, c, s], atol=1e-15)
    np.testing.assert_allclose(local[J("spine2") - 1], [r, 0, -r, 0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(local[J("left_hip") - 1], ID6, atol=1e-15)
    # spine2 relative angular velocity (0, 0, 2) in the spine1 frame Rz(90) Rx(30)
    w = block(S, x, "body_local_angvel").reshape(21, 3)
    np.testing.assert_allclose(w[J("spine2") - 1], [0.0, 2 * s, 2 * c], atol=1e-14)
    # spine1 relative to the pelvis Rz(90): the world z rate stays z
    np.testing.assert_allclose(w[J("spine1") - 1], [0.0, 0.0, 3.0], atol=1e-14)
    key = block(S, x, "key_joint_pos").reshape(10, 3)
    np.testing.assert_allclose(key[KEY_BODY_JOINTS.index("left_knee")], [-0.5, 0, -0.4], atol=1e-15)
    np.testing.assert_allclose(key[KEY_BODY_JOINTS.index("right_foot")], 0.0, atol=1e-15)
    np.testing.assert_allclose(block(S, x, "root_tilt"), ID6, atol=1e-15)
    np.testing.assert_allclose(block(S, x, "root_linvel"), [0.0, -1.0, 0.0], atol=1e-15)


def test_root_tilt_is_heading_free():
    pos, rot, lin, ang = body_chain()
    rot[0] = rot_z(1.2) @ rot_y(0.3)
    tilt = block(
        ft.BODY_DISC_FEATURES_STRUCTURE, ft.body_disc_features(pos, rot, lin, ang), "root_tilt"
    )
    np.testing.assert_allclose(tilt, matrix_to_rot6d(rot_y(0.3)), atol=1e-15)


@pytest.mark.parametrize("fn", [ft.body_features, ft.body_disc_features])
def test_body_features_invariant_to_yaw_and_horizontal_shift(rng, fn):
    state = random_state(rng)
    moved = yaw_move(state, 2.1, np.array([3.0, -4.0, 0.0]))
    np.testing.assert_allclose(fn(*moved), fn(*state), atol=1e-12)
    # a tilt of the whole body is not an invariance
    R = rot_x(0.3)
    pos, rot, lin, ang = state
    tilted = (pos @ R.T, R @ rot, lin @ R.T, ang @ R.T)
    assert not np.allclose(fn(*tilted), fn(*state))


def test_body_features_accept_22_body_joints_and_batches(rng):
    state = random_state(rng, batch=(3,))
    full = ft.body_features(*state)
    assert full.shape == (3, 319)
    np.testing.assert_allclose(ft.body_features(*(a[:, :22] for a in state)), full)
    np.testing.assert_allclose(full[1], ft.body_features(*(a[1] for a in state)))
    disc = ft.body_disc_features(*state)
    np.testing.assert_allclose(disc[2], ft.body_disc_features(*(a[2] for a in state)))


def hand_chain():
    """Wrist -> index1 -> index2 with known poses; the other fingers copy the wrist."""
    parent_rot = rot_z(np.pi / 2)
    wrist_rot = parent_rot @ rot_x(0.5)
    rot = np.tile(wrist_rot, (16, 1, 1))
    rot[H("right_index1")] = wrist_rot @ rot_z(0.2)
    rot[H("right_index2")] = rot[H("right_index1")] @ rot_z(0.3)
    wrist = np.array([0.3, 0.1, 1.0])
    pos = np.tile(wrist, (16, 1))
    pos[H("right_index1")] = wrist + wrist_rot @ [0.1, 0.0, 0.0]
    pos[H("right_index2")] = pos[H("right_index1")] + rot[H("right_index1")] @ [0.03, 0.0, 0.0]
    ang = np.zeros((16, 3))
    parent_w = np.array([0.0, 0.0, 1.0])
    ang[:] = parent_w
    ang[H("right_index1")] = parent_w + wrist_rot @ [0.0, 0.0, 4.0]
    tips = np.tile(wrist, (5, 1))
    tips[0] = wrist + wrist_rot @ [0.15, 0.01, 0.0]
    return pos, rot, ang, tips, parent_rot, parent_w


def test_hand_features_of_a_chain():
    pos, rot, ang, _, parent_rot, parent_w = hand_chain()
    x = ft.hand_features(pos, rot, ang, parent_rot, parent_w)
    S = ft.HAND_FEATURES_STRUCTURE
    assert x.shape == (192,)
    local = block(S, x, "hand_local_rot").reshape(16, 6)
    np.testing.assert_allclose(local[0], matrix_to_rot6d(rot_x(0.5)), atol=1e-15)
    np.testing.assert_allclose(local[H("right_index1")], matrix_to_rot6d(rot_z(0.2)), atol=1e-15)
    np.testing.assert_allclose(local[H("right_index2")], matrix_to_rot6d(rot_z(0.3)), atol=1e-15)
    np.testing.assert_allclose(local[H("right_thumb1")], ID6, atol=1e-15)
    w = block(S, x, "hand_local_angvel").reshape(16, 3)
    np.testing.assert_allclose(w[0], 0.0, atol=1e-15)  # turns with its parent
    np.testing.assert_allclose(w[H("right_index1")], [0.0, 0.0, 4.0], atol=1e-14)
    np.testing.assert_allclose(w[H("right_index2")], [0.0, 0.0, -4.0], atol=1e-14)
    xh = block(S, x, "hand_joint_pos").reshape(16, 3)
    np.testing.assert_allclose(xh[0], 0.0, atol=1e-15)
    np.testing.assert_allclose(xh[H("right_index1")], [0.1, 0.0, 0.0], atol=1e-15)
    want = [0.1 + 0.03 * np.cos(0.2), 0.03 * np.sin(0.2), 0.0]
    np.testing.assert_allclose(xh[H("right_index2")], want, atol=1e-15)


def test_hand_disc_features_use_fingertips():
    pos, rot, ang, tips, parent_rot, parent_w = hand_chain()
    x = ft.hand_disc_features(pos, rot, ang, tips, parent_rot, parent_w)
    assert x.shape == (159,)
    S = ft.HAND_DISC_FEATURES_STRUCTURE
    tip = block(S, x, "fingertip_pos").reshape(5, 3)
    np.testing.assert_allclose(tip[0], [0.15, 0.01, 0.0], atol=1e-15)
    full = ft.hand_features(pos, rot, ang, parent_rot, parent_w)
    np.testing.assert_array_equal(x[:144], full[:144])


def test_hand_features_invariant_to_any_rigid_motion(rng):
    pos, rot, ang, tips, parent_rot, parent_w = hand_chain()
    pos = pos + rng.normal(scale=0.01, size=pos.shape)
    rot = rot @ random_rots(rng, (16,))
    ang = rng.normal(size=ang.shape)
    R = axis_angle_to_matrix([0.3, -1.0, 0.4])
    t = np.array([1.0, 2.0, -0.5])
    a = ft.hand_disc_features(pos, rot, ang, tips, parent_rot, parent_w)
    b = ft.hand_disc_features(
        pos @ R.T + t, R @ rot, ang @ R.T, tips @ R.T + t, R @ parent_rot, R @ parent_w
    )
    np.testing.assert_allclose(a, b, atol=1e-12)
    assert ft.hand_features(pos[None], rot[None], ang[None], parent_rot[None]).shape == (1, 192)
    two = [np.stack([v, v]) for v in (pos, rot, ang)]
    batched = ft.hand_features(*two, parent_rot)  # one fixed mount for a batch of hands
    np.testing.assert_allclose(batched, np.stack([ft.hand_features(pos, rot, ang, parent_rot)] * 2))


def test_reference_transforms_round_trip(rng):
    obj_pos, obj_rot = np.array([1.0, 0.0, 0.0]), rot_z(np.pi / 2)
    np.testing.assert_allclose(
        ft.reference_in_world([[0.1, 0.0, 0.0]], obj_pos, obj_rot), [[1.0, 0.1, 0.0]], atol=1e-15
    )
    x = rng.normal(size=(16, 3))
    R = random_rots(rng, (16,))
    obj_rot = random_rots(rng, ())
    x_obj = ft.to_object_frame(x, obj_pos, obj_rot)
    np.testing.assert_allclose(ft.reference_in_world(x_obj, obj_pos, obj_rot), x, atol=1e-14)
    r_obj = ft.rotations_to_object_frame(R, obj_rot)
    np.testing.assert_allclose(ft.reference_rotations_in_world(r_obj, obj_rot), R, atol=1e-14)


def test_object_features_known_values():
    x = ft.object_features(
        root_pos=[1.0, 1.0, 0.9],
        root_rot=rot_z(np.pi / 2) @ rot_x(0.2),
        obj_pos=[1.0, 2.0, 0.8],
        obj_rot=rot_z(np.pi / 2),
        obj_linvel=[0.0, 1.0, 0.0],
        obj_angvel=[1.0, 0.0, 0.0],
    )
    np.testing.assert_allclose(x, [1, 0, -0.1, *ID6, 1, 0, 0, 0, -1, 0], atol=1e-15)


def test_hand_object_goals_known_values():
    root_rot = rot_z(np.pi / 2)
    hand_rot = np.tile(np.eye(3), (16, 1, 1))
    hand_pos = np.zeros((16, 3))
    ref_pos = hand_pos.copy()
    ref_pos[3] = [0.1, 0.0, 0.0]
    g_x = ft.position_goal(root_rot, hand_pos, ref_pos).reshape(16, 3)
    np.testing.assert_allclose(g_x[3], [0.0, -0.1, 0.0], atol=1e-15)
    np.testing.assert_allclose(np.delete(g_x, 3, axis=0), 0.0)
    # whole reference hand rotated rigidly about the wrist: only the wrist differs
    Q = rot_y(0.4)
    g_t = ft.rotation_goal(hand_rot, Q @ hand_rot).reshape(16, 6)
    np.testing.assert_allclose(g_t[0], matrix_to_rot6d(Q), atol=1e-15)
    np.testing.assert_allclose(g_t[1:], np.tile(ID6, (15, 1)), atol=1e-15)
    ref_rot = hand_rot.copy()
    ref_rot[H("right_index2")] = rot_x(0.3)  # index2 bends relative to index1
    g_t = ft.rotation_goal(hand_rot, ref_rot).reshape(16, 6)
    np.testing.assert_allclose(g_t[H("right_index2")], matrix_to_rot6d(rot_x(0.3)), atol=1e-15)
    np.testing.assert_allclose(g_t[H("right_index3")], matrix_to_rot6d(rot_x(-0.3)), atol=1e-15)
    g_xi = ft.trajectory_goal([0, 0, 0.9], root_rot, [0.2, 0, 1.0], [1, 0, 0.9], [0.2, 0, 1.5])
    np.testing.assert_allclose(g_xi, [0, -1, 0, 0, 0, 0.5], atol=1e-15)


def test_contacts():
    f = np.zeros(39)
    f[[3, 21, 38]] = [0.5, 2.0, 9.0]
    c = ft.binary_contacts(f)
    assert c.dtype == bool and c.sum() == 3 and c[21] and not c[0]
    assert ft.binary_contacts(f, threshold=1.0).sum() == 2
    c_bar = np.zeros(16)
    c_bar[[0, 1, 2]] = 1
    cur = np.zeros(16, dtype=bool)
    cur[[1, 5]] = True
    g = ft.contact_goal(c_bar, cur)
    assert g.shape == (32,) and g.dtype == np.float64
    np.testing.assert_array_equal(g[:16], c_bar)
    np.testing.assert_array_equal(np.flatnonzero(g[16:]), [1])


def test_wrist_table_distance():
    c, e = np.array([0.0, 0.0, 0.7]), np.array([0.5, 0.4, 0.05])
    eye = np.eye(3)
    assert ft.wrist_table_distance([0.1, 0.2, 1.0], c, eye, e) == pytest.approx(0.25)
    assert ft.wrist_table_distance([0.6, 0.0, 0.75], c, eye, e) == pytest.approx(0.1)
    assert ft.wrist_table_distance([0.8, 0.8, 0.75], c, eye, e) == pytest.approx(0.5)
    assert ft.wrist_table_distance(c, c, eye, e) == pytest.approx(-0.05)
    # the table yawed by 90 deg: its local y (0.4 m) now lies along world x
    assert ft.wrist_table_distance([0.45, 0.0, 0.7], c, rot_z(np.pi / 2), e) == pytest.approx(0.05)


def test_hoi_features_layout(rng):
    kw = dict(
        root_pos=rng.normal(size=3),
        root_rot=random_rots(rng, ()),
        obj_pos=rng.normal(size=3),
        obj_rot=random_rots(rng, ()),
        obj_linvel=rng.normal(size=3),
        obj_angvel=rng.normal(size=3),
        hand_pos=rng.normal(size=(16, 3)),
        hand_rot=random_rots(rng, (16,)),
        ref_hand_pos=rng.normal(size=(16, 3)),
        ref_hand_rot=random_rots(rng, (16,)),
        target_contacts=rng.integers(0, 2, 16),
        contacts=rng.integers(0, 2, 16),
        root_target=rng.normal(size=3),
        wrist_target=rng.normal(size=3),
        contact_forces=rng.uniform(0, 5, 39),
        wrist_table=0.12,
        phase=0.4,
    )
    x = ft.hoi_features(**kw)
    S = ft.HOI_FEATURES_STRUCTURE
    assert x.shape == (238,)
    np.testing.assert_array_equal(
        block(S, x, "goal_rotation"), ft.rotation_goal(kw["hand_rot"], kw["ref_hand_rot"])
    )
    np.testing.assert_array_equal(
        block(S, x, "goal_trajectory"),
        ft.trajectory_goal(
            kw["root_pos"], kw["root_rot"], kw["hand_pos"][0], kw["root_target"], kw["wrist_target"]
        ),
    )
    np.testing.assert_array_equal(block(S, x, "contact_forces"), kw["contact_forces"])
    np.testing.assert_array_equal(
        block(S, x, "achieved_contacts"), kw["target_contacts"] * kw["contacts"]
    )
    assert block(S, x, "wrist_table_distance") == [0.12] and block(S, x, "phase") == [0.4]
    # the goal features are invariant to yawing and shifting the whole scene
    Y, t = rot_z(-0.9), np.array([2.0, 1.0, 0.0])
    moved = dict(kw)
    for k in ("root_pos", "obj_pos", "root_target", "wrist_target"):
        moved[k] = Y @ kw[k] + t
    for k in ("hand_pos", "ref_hand_pos"):
        moved[k] = kw[k] @ Y.T + t
    for k in ("obj_linvel", "obj_angvel"):
        moved[k] = Y @ kw[k]
    for k in ("root_rot", "obj_rot", "hand_rot", "ref_hand_rot"):
        moved[k] = Y @ kw[k]
    np.testing.assert_allclose(ft.hoi_features(**moved), x, atol=1e-12)
    batched = {k: np.stack([v, v]) for k, v in kw.items()}
    np.testing.assert_allclose(ft.hoi_features(**batched), np.stack([x, x]))


@pytest.mark.parametrize(
    ("call", "msg"),
    [
        (
            lambda: ft.body_features(
                np.zeros((37, 2)), *random_state(np.random.default_rng(1))[1:]
            ),
            r"pos must have shape \(\.\.\., 22 or 37, 3\) in HUMANOID_JOINTS order, got \(37, 2\)",
        ),
        (
            lambda: ft.body_disc_features(*random_state(np.random.default_rng(1), n=21)),
            r"pos must have shape \(\.\.\., 22 or 37, 3\)",
        ),
        (
            lambda: ft.hand_features(
                np.zeros((15, 3)), np.zeros((16, 3, 3)), np.zeros((16, 3)), np.eye(3)
            ),
            r"hand_pos must have shape \(\.\.\., 16, 3\), got \(15, 3\)",
        ),
        (
            lambda: ft.hand_features(
                np.zeros((16, 3)), np.zeros((16, 3, 3)), np.zeros((16, 3)), np.eye(4)
            ),
            r"wrist_parent_rot must have shape \(\.\.\., 3, 3\)",
        ),
        (
            lambda: ft.hand_disc_features(
                np.zeros((16, 3)),
                np.zeros((16, 3, 3)),
                np.zeros((16, 3)),
                np.zeros((4, 3)),
                np.eye(3),
            ),
            r"fingertip_pos must have shape \(\.\.\., 5, 3\)",
        ),
        (lambda: ft.contact_goal(np.zeros(15), np.zeros(16)), r"target_contacts must have shape"),
        (lambda: ft.reference_in_world(np.zeros((4, 3)), np.zeros(3), np.eye(3)[:2]), r"obj_rot"),
        (lambda: ft.binary_contacts(1.0), r"forces must have shape \(\.\.\., K\)"),
        (
            lambda: ft.wrist_table_distance(np.zeros(3), np.zeros(3), np.eye(3), np.ones(2)),
            r"table_half_extents must have shape \(\.\.\., 3\)",
        ),
    ],
)
def test_errors_name_argument_and_shape(call, msg):
    with pytest.raises(ValueError, match=msg):
        call()


def test_euler_hinges_feed_local_rotations():
    # a joint built from its three hinges reads back as Rx(a) Ry(b) Rz(c) in the features
    pos, rot, ang, _, parent_rot, _ = hand_chain()
    rot[H("right_middle1")] = rot[0] @ euler_xyz_to_matrix(0.1, 0.2, 0.3)
    x = ft.hand_features(pos, rot, ang, parent_rot)
    local = block(ft.HAND_FEATURES_STRUCTURE, x, "hand_local_rot").reshape(16, 6)
    want = matrix_to_rot6d(rot_x(0.1) @ rot_y(0.2) @ rot_z(0.3))
    np.testing.assert_allclose(local[H("right_middle1")], want, atol=1e-15)
