"""State features of the hand prior, the body prior and the hand-object policy.

Pure functions on world-frame kinematic arrays (numpy in, numpy out); the environments
extract the arrays from MuJoCo and the reference-motion code from forward kinematics of a
clip, and both call the functions here, so demo and policy features share one code path.

Inputs, in :data:`~smplx_assets.humanoid.skeleton.HUMANOID_JOINTS` order (or a subset, as stated):
joint world positions ``pos (..., J, 3)``, world rotation matrices ``rot (..., J, 3, 3)``
(columns = the body's axes), world linear velocities ``linvel (..., J, 3)`` and world angular
velocities ``angvel (..., J, 3)``. Leading batch dimensions are allowed everywhere. Rotations
in outputs are 6D (:func:`~hoi_envs.util.rotations.matrix_to_rot6d`). Every function's output
size is a ``*_SIZE`` constant and its blocks are listed in ``*_STRUCTURE`` (name -> size,
in order), for ``observation_structure``.

Frames (where the paper is silent):

* "Root-relative" means the root's *heading frame* ``H = Rz(yaw of pelvis)``
  (:func:`~hoi_envs.util.rotations.heading_matrix`), as in AMP/ASE: translation-invariant and
  invariant to rotations about the vertical, while gravity stays ``-z``. A vector ``v``
  becomes ``H^T v``, a rotation ``R`` becomes ``H^T R``, a position ``H^T (p - p_root)``.
* Velocities are absolute world velocities expressed in ``H`` (ASE), not differences to
  the root velocity.
* "Local" (parent-relative) rotations are ``R_parent^T R_j``; local angular velocities are
  ``R_parent^T (w_j - w_parent)`` (3 numbers per joint, in the parent frame). The paper's
  ``theta_dot_h in R^{16x6}`` has no defined meaning for a rate in 6D; we use the 3-vector
  (a pure function of one state, no finite difference needed).

Modules: :mod:`~hoi_envs.task.features.layout` (index tables, block layouts, sizes),
:mod:`~hoi_envs.task.features.prior` (hand and body prior features),
:mod:`~hoi_envs.task.features.hoi` (object, reference and goal features of ``phi_ho``),
:mod:`~hoi_envs.task.features.fused` (scalar helpers of the environments' per-step path,
whose features :mod:`hoi_envs.envs.step_features` computes equal to the functions here
within floating-point rounding). Everything is re-exported here.
"""

from __future__ import annotations

from hoi_envs.task.features.hoi import *  # noqa: F403
from hoi_envs.task.features.layout import *  # noqa: F403
from hoi_envs.task.features.prior import *  # noqa: F403
