"""Rotation conversions: hand-computed values, round trips, MuJoCo/SciPy cross-checks."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hoi_envs.util import rotations as rt

S2 = np.sqrt(0.5)


def random_quats(rng: np.random.Generator, n: int) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def test_quat_to_matrix_known_rotations():
    rz90 = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(rt.quat_to_matrix([S2, 0, 0, S2]), rz90, atol=1e-15)
    np.testing.assert_allclose(rt.quat_to_matrix([1.0, 0, 0, 0]), np.eye(3))
    # non-unit and negated inputs give the same matrix
    np.testing.assert_allclose(rt.quat_to_matrix([-2 * S2, 0, 0, -2 * S2]), rz90, atol=1e-15)


def test_quat_to_matrix_matches_mujoco(rng):
    for q in random_quats(rng, 5):
        m = np.zeros(9)
        mujoco.mju_quat2Mat(m, q)
        np.testing.assert_allclose(rt.quat_to_matrix(q), m.reshape(3, 3), atol=1e-14)


def test_quat_multiply_matches_mujoco_and_matrices(rng):
    q1, q2 = random_quats(rng, 2)
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, q1, q2)
    np.testing.assert_allclose(rt.quat_multiply(q1, q2), out, atol=1e-15)
    np.testing.assert_allclose(
        rt.quat_to_matrix(rt.quat_multiply(q1, q2)),
        rt.quat_to_matrix(q1) @ rt.quat_to_matrix(q2),
        atol=1e-14,
    )
    np.testing.assert_allclose(
        rt.quat_multiply(q1, rt.quat_conjugate(q1)), [1.0, 0, 0, 0], atol=1e-15
    )


def test_quat_apply_matches_matrix(rng):
    q = random_quats(rng, 4)
    v = rng.normal(size=(4, 3))
    want = np.einsum("nij,nj->ni", rt.quat_to_matrix(q), v)
    np.testing.assert_allclose(rt.quat_apply(q, v), want, atol=1e-14)


def test_matrix_quat_round_trip_canonical_sign(rng):
    q = random_quats(rng, 200)
    q[:50] = np.where(q[:50, :1] < 0, q[:50], -q[:50])  # some with w < 0
    back = rt.matrix_to_quat(rt.quat_to_matrix(q))
    assert np.all(back[:, 0] >= 0)
    np.testing.assert_allclose(back, q * np.sign(q[:, :1]), atol=1e-12)


def test_matrix_to_quat_near_180_degrees():
    for axis in np.eye(3):
        R = rt.axis_angle_to_matrix(np.pi * axis)
        q = rt.matrix_to_quat(R)
        np.testing.assert_allclose(np.abs(q), np.r_[0.0, axis], atol=1e-12)


def test_axis_angle_known_values():
    np.testing.assert_allclose(
        rt.axis_angle_to_matrix([0, 0, np.pi / 2]), rt.quat_to_matrix([S2, 0, 0, S2]), atol=1e-15
    )
    np.testing.assert_allclose(rt.axis_angle_to_quat([np.pi / 2, 0, 0]), [S2, S2, 0, 0])
    np.testing.assert_allclose(rt.quat_to_axis_angle([S2, 0, -S2, 0]), [0, -np.pi / 2, 0])
    # q and -q: same rotation vector, angle in [0, pi]
    np.testing.assert_allclose(rt.quat_to_axis_angle([-S2, 0, S2, 0]), [0, -np.pi / 2, 0])


def test_axis_angle_small_angles_first_order():
    aa = np.array([1e-9, -2e-9, 3e-9])
    R = rt.axis_angle_to_matrix(aa)
    K = np.array([[0, -aa[2], aa[1]], [aa[2], 0, -aa[0]], [-aa[1], aa[0], 0]])
    np.testing.assert_allclose(R, np.eye(3) + K, atol=1e-17)
    np.testing.assert_allclose(rt.matrix_to_axis_angle(R), aa, rtol=1e-6, atol=1e-18)
    np.testing.assert_allclose(rt.quat_to_axis_angle(rt.axis_angle_to_quat(aa)), aa, rtol=1e-9)
    np.testing.assert_array_equal(rt.matrix_to_axis_angle(np.eye(3)), np.zeros(3))


def test_axis_angle_round_trips(rng):
    axis = rng.normal(size=(100, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    aa = axis * rng.uniform(0.0, np.pi - 1e-3, size=(100, 1))
    np.testing.assert_allclose(rt.matrix_to_axis_angle(rt.axis_angle_to_matrix(aa)), aa, atol=1e-10)
    np.testing.assert_allclose(rt.quat_to_axis_angle(rt.axis_angle_to_quat(aa)), aa, atol=1e-12)
    want = Rotation.from_rotvec(aa).as_matrix()
    np.testing.assert_allclose(rt.axis_angle_to_matrix(aa), want, atol=1e-14)


def test_axis_angle_at_pi_round_trips_the_matrix():
    aa = np.pi * np.array([0.0, 0.6, 0.8])
    R = rt.axis_angle_to_matrix(aa)
    np.testing.assert_allclose(rt.axis_angle_to_matrix(rt.matrix_to_axis_angle(R)), R, atol=1e-12)
    assert np.linalg.norm(rt.matrix_to_axis_angle(R)) == pytest.approx(np.pi)


def test_rot6d_layout_is_first_two_columns():
    R = np.arange(9.0).reshape(3, 3)
    np.testing.assert_array_equal(rt.matrix_to_rot6d(R), [0, 3, 6, 1, 4, 7])
    np.testing.assert_array_equal(rt.matrix_to_rot6d(np.eye(3)), [1, 0, 0, 0, 1, 0])


def test_rot6d_round_trip_and_gram_schmidt(rng):
    R = rt.quat_to_matrix(random_quats(rng, 50))
    np.testing.assert_allclose(rt.rot6d_to_matrix(rt.matrix_to_rot6d(R)), R, atol=1e-14)
    # a non-orthonormal 6D: first column keeps its direction, result is a rotation
    out = rt.rot6d_to_matrix([2.0, 0.0, 0.0, 1.0, 3.0, 0.0])
    np.testing.assert_allclose(out, np.eye(3), atol=1e-15)
    out = rt.rot6d_to_matrix(rng.normal(size=(20, 6)))
    np.testing.assert_allclose(
        out @ np.swapaxes(out, -1, -2), np.broadcast_to(np.eye(3), out.shape), atol=1e-14
    )
    np.testing.assert_allclose(np.linalg.det(out), 1.0)
    q = random_quats(rng, 3)
    np.testing.assert_allclose(
        rt.rot6d_to_quat(rt.quat_to_rot6d(q)), q * np.sign(q[:, :1]), atol=1e-12
    )


def test_geodesic_known_angles():
    eye = np.eye(3)
    assert rt.geodesic_angle(eye, rt.rot_z(0.3)) == pytest.approx(0.3, abs=1e-15)
    assert rt.geodesic_angle(rt.rot_x(np.pi), eye) == pytest.approx(np.pi, abs=1e-15)
    assert rt.geodesic_angle(rt.rot_y(1e-8), eye) == pytest.approx(1e-8, rel=1e-6)
    R = rt.euler_xyz_to_matrix(0.3, -0.2, 1.1)
    assert rt.geodesic_angle(R, R) == pytest.approx(0.0, abs=1e-15)
    # left-invariance: angle(A R1, A R2) == angle(R1, R2)
    assert rt.geodesic_angle(R @ rt.rot_x(0.5), R @ rt.rot_x(-0.2)) == pytest.approx(0.7)


def test_quat_geodesic_sign_robust_and_matches_matrix(rng):
    q1, q2 = random_quats(rng, 2), random_quats(rng, 2)
    a = rt.quat_geodesic_angle(q1, q2)
    np.testing.assert_allclose(rt.quat_geodesic_angle(q1, -q2), a, atol=1e-14)
    np.testing.assert_allclose(rt.quat_geodesic_angle(-q1, q2), a, atol=1e-14)
    np.testing.assert_allclose(
        a, rt.geodesic_angle(rt.quat_to_matrix(q1), rt.quat_to_matrix(q2)), atol=1e-12
    )
    assert rt.quat_geodesic_angle([1, 0, 0, 0], [-1, 0, 0, 0]) == 0.0
    assert rt.quat_geodesic_angle([1, 0, 0, 0], [S2, S2, 0, 0]) == pytest.approx(np.pi / 2)


def test_angular_velocity_world_and_body(rng):
    R0 = rt.quat_to_matrix(random_quats(rng, 1))[0]
    w, dt = np.array([0.4, -1.0, 2.0]), 1.0 / 30.0
    np.testing.assert_allclose(
        rt.angular_velocity(R0, rt.axis_angle_to_matrix(w * dt) @ R0, dt), w, atol=1e-12
    )
    np.testing.assert_allclose(
        rt.angular_velocity(R0, R0 @ rt.axis_angle_to_matrix(w * dt), dt, frame="body"),
        w,
        atol=1e-12,
    )
    with pytest.raises(ValueError, match="dt must be > 0"):
        rt.angular_velocity(R0, R0, 0.0)
    with pytest.raises(ValueError, match="frame"):
        rt.angular_velocity(R0, R0, dt, frame="parent")


def test_euler_xyz_is_intrinsic_hinge_product():
    a, b, c = 0.3, -0.7, 1.9
    want = rt.rot_x(a) @ rt.rot_y(b) @ rt.rot_z(c)
    np.testing.assert_allclose(rt.euler_xyz_to_matrix(a, b, c), want, atol=1e-15)
    # SciPy: upper-case axes are intrinsic
    np.testing.assert_allclose(want, Rotation.from_euler("XYZ", [a, b, c]).as_matrix(), atol=1e-15)
    np.testing.assert_allclose(rt.rot_z(np.pi / 2) @ [1.0, 0, 0], [0, 1.0, 0], atol=1e-16)


def test_euler_round_trip_in_range(rng):
    ang = np.stack(
        (
            rng.uniform(-np.pi, np.pi, 300),
            rng.uniform(-np.pi / 2 + 1e-3, np.pi / 2 - 1e-3, 300),
            rng.uniform(-np.pi, np.pi, 300),
        ),
        axis=-1,
    )
    R = rt.euler_xyz_to_matrix(ang[:, 0], ang[:, 1], ang[:, 2])
    back = rt.matrix_to_euler_xyz(R)
    np.testing.assert_allclose(back, ang, atol=1e-9)
    # any rotation decomposes into in-range angles that rebuild it
    R = rt.quat_to_matrix(random_quats(rng, 300))
    e = rt.matrix_to_euler_xyz(R)
    assert np.all(np.abs(e[:, [0, 2]]) <= np.pi) and np.all(np.abs(e[:, 1]) <= np.pi / 2)
    np.testing.assert_allclose(rt.euler_xyz_to_matrix(*e.T), R, atol=1e-12)


def test_euler_gimbal_lock():
    R = rt.euler_xyz_to_matrix(0.4, np.pi / 2, -0.3)
    e = rt.matrix_to_euler_xyz(R)
    assert e[1] == pytest.approx(np.pi / 2) and e[2] == 0.0
    np.testing.assert_allclose(rt.euler_xyz_to_matrix(*e), R, atol=1e-12)


def test_heading_of_tilted_body():
    R = rt.rot_z(0.8) @ rt.rot_y(0.4) @ rt.rot_x(-0.3)
    assert rt.heading_angle(R) == pytest.approx(0.8)
    np.testing.assert_allclose(rt.heading_matrix(R), rt.rot_z(0.8), atol=1e-15)
    np.testing.assert_allclose(rt.heading_matrix(np.eye(3)), np.eye(3))


def test_batches_keep_leading_dims(rng):
    q = random_quats(rng, 6).reshape(2, 3, 4)
    R = rt.quat_to_matrix(q)
    assert R.shape == (2, 3, 3, 3)
    assert rt.matrix_to_quat(R).shape == (2, 3, 4)
    assert rt.matrix_to_rot6d(R).shape == (2, 3, 6)
    assert rt.geodesic_angle(R, R[:, :1]).shape == (2, 3)
    assert rt.matrix_to_euler_xyz(R).shape == (2, 3, 3)
    assert rt.euler_xyz_to_matrix(np.zeros((2, 3)), 0.1, 0.2).shape == (2, 3, 3, 3)
    np.testing.assert_allclose(rt.quat_to_matrix(q)[1, 2], rt.quat_to_matrix(q[1, 2]))


@pytest.mark.parametrize(
    ("fn", "arg", "msg"),
    [
        (rt.quat_to_matrix, np.zeros(3), r"q must have shape \(\.\.\., 4\), got \(3,\)"),
        (rt.matrix_to_quat, np.zeros((3, 4)), r"R must have shape \(\.\.\., 3, 3\), got \(3, 4\)"),
        (rt.axis_angle_to_matrix, np.zeros(4), r"aa must have shape \(\.\.\., 3\)"),
        (rt.rot6d_to_matrix, np.zeros(5), r"d6 must have shape \(\.\.\., 6\)"),
        (rt.quat_to_matrix, np.zeros(4), "zero-norm"),
        (rt.rot6d_to_matrix, np.array([1.0, 0, 0, 2.0, 0, 0]), "parallel"),
        (rt.rot6d_to_matrix, np.zeros(6), "zero first column"),
    ],
)
def test_errors_name_argument_and_shape(fn, arg, msg):
    with pytest.raises(ValueError, match=msg):
        fn(arg)
