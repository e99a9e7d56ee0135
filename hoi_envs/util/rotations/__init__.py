"""Rotation conversions shared by the environments and the reference-motion code.

Conventions (the whole toolkit uses them):

* Quaternions are MuJoCo-ordered ``(w, x, y, z)``, Hamilton product, unit norm. Functions
  that return quaternions return the canonical sign ``w >= 0``; functions that take them
  normalise their input (so ``q`` and ``-q`` and non-unit inputs are accepted).
* Rotation matrices act on column vectors, ``v_world = R @ v_local``; a body's world
  rotation has the body's local axes as its columns.
* Axis-angle is the rotation vector ``theta * axis`` with ``theta`` in ``[0, pi]``.
* 6D (Zhou et al., 2019) is the first two *columns* of the matrix, flattened as
  ``[R[:, 0], R[:, 1]] = [R00, R10, R20, R01, R11, R21]``; back to a matrix by
  Gram-Schmidt.
* Euler: each humanoid ball joint is 3 hinges about the body's x, y, z axes, applied in
  this order (intrinsic), so ``R = Rx(a) @ Ry(b) @ Rz(c)``.
* Heading: the yaw of the body's local x axis projected on the ground plane (as ASE's
  ``calc_heading``); ``z`` is up.

Every function accepts leading batch dimensions: ``(..., 4)`` quaternions, ``(..., 3, 3)``
matrices, ``(..., 3)`` rotation vectors and ``(..., 6)`` 6D rotations. Wrong trailing shapes
raise ``ValueError`` naming the argument.
"""

# NOTE: the functions live in two modules; this package re-exports all of them, so
# `from hoi_envs.util.rotations import ...` is the one import path.
from hoi_envs.util.rotations.angles import (
    angular_velocity,
    euler_xyz_to_matrix,
    geodesic_angle,
    heading_angle,
    heading_matrix,
    matrix_to_euler_xyz,
    quat_geodesic_angle,
    rot_x,
    rot_y,
    rot_z,
)
from hoi_envs.util.rotations.conversions import (
    FloatArray,
    axis_angle_to_matrix,
    axis_angle_to_quat,
    check_shape,
    matrix_to_axis_angle,
    matrix_to_quat,
    matrix_to_rot6d,
    quat_apply,
    quat_conjugate,
    quat_multiply,
    quat_normalize,
    quat_to_axis_angle,
    quat_to_matrix,
    quat_to_rot6d,
    rot6d_to_matrix,
    rot6d_to_quat,
)

__all__ = [
    "FloatArray",
    "angular_velocity",
    "axis_angle_to_matrix",
    "axis_angle_to_quat",
    "check_shape",
    "euler_xyz_to_matrix",
    "geodesic_angle",
    "heading_angle",
    "heading_matrix",
    "matrix_to_axis_angle",
    "matrix_to_euler_xyz",
    "matrix_to_quat",
    "matrix_to_rot6d",
    "quat_apply",
    "quat_conjugate",
    "quat_geodesic_angle",
    "quat_multiply",
    "quat_normalize",
    "quat_to_axis_angle",
    "quat_to_matrix",
    "quat_to_rot6d",
    "rot6d_to_matrix",
    "rot6d_to_quat",
    "rot_x",
    "rot_y",
    "rot_z",
]
