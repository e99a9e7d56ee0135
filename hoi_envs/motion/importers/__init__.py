"""Importers of the user's own licensed motion data: GRAB, AMASS (SMPL-X/SMPL-H), BVH.

* :mod:`~hoi_envs.motion.importers.grab` -- GRAB sequences -> clip + hand pose references
  Ψ + target trajectories ξ (paper appendix B.2), GOAL / IMoS splits;
* :mod:`~hoi_envs.motion.importers.amass` -- AMASS ``.npz`` -> clip;
* :mod:`~hoi_envs.motion.importers.bvh` -- BVH parser; :mod:`~.bvh_names` -- joint naming
  families; :mod:`~.bvh_retarget` -- retargeting to SMPL-X, ground contact, quality figures.

Everything lands in a user directory (``python -m hoi_envs.motion import ...``), never in
the shipped library: SMPL-X, MANO, GRAB and AMASS forbid redistribution.
"""

from hoi_envs.motion.importers.common import ImportFormatError

__all__ = ["ImportFormatError"]
