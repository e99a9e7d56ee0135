"""Evaluation metrics of the paper (section 5.2.2, appendix C.1) as pure functions.

Numpy in, numpy / float / small dataclasses out; SI units throughout (m, m^3, s, fractions).
The environments and the evaluation script only wire these together; :mod:`.table` renders
the paper's Table 2 layout in display units.
"""

from hoi_envs.metrics.broad_phase import FclBroadPhase, grid_reach
from hoi_envs.metrics.contact import CONTACT_THRESHOLD, contact_ratio, signed_distance
from hoi_envs.metrics.grasp import GRASP_HOLD_S, SUPPORT_TOLERANCE, grasp_success_from_track
from hoi_envs.metrics.ground import (
    FOOT_CONTACT_HEIGHT,
    FOOT_SKATING_VELOCITY,
    GroundDistance,
    foot_skating,
    ground_distance,
    lowest_heights,
    lowest_point_track,
)
from hoi_envs.metrics.hand_shapes import (
    Box,
    Capsule,
    ConvexPiece,
    MeshShape,
    Sphere,
    as_hand_shapes,
    shapes_from_mujoco,
    winding_number,
)

# NOTE: re-exporting the function `interpenetration` shadows the submodule attribute of the
# same name: `from hoi_envs.metrics import interpenetration` gives the function. Import the
# module's other names with `from hoi_envs.metrics.interpenetration import ...`.
from hoi_envs.metrics.interpenetration import (
    DEFAULT_VOXEL_PITCH,
    EVAL_FRAMES,
    Interpenetration,
    approach_frames,
    interpenetration,
    manipulation_frames,
    mean_interpenetration,
)
from hoi_envs.metrics.sdf import DEFAULT_MARGIN, DEFAULT_RESOLUTION, ObjectSDF
from hoi_envs.metrics.smoothing import (
    DEFAULT_SIGMA_FRAMES,
    gaussian_smooth,
    make_sign_continuous,
    smooth_axis_angle,
    smooth_quaternions,
)
from hoi_envs.metrics.surface import (
    DEFAULT_DENSITY_PER_M2,
    GeomSurfaceSamples,
    lowest_points,
    posed_points,
    sample_geom_surface_points,
)
from hoi_envs.metrics.table import (
    COLUMNS,
    metrics_table_json,
    metrics_table_markdown,
    write_metrics_table,
)
from hoi_envs.metrics.trajectory import (
    TARGET_RADIUS,
    TARGET_WINDOW_S,
    TargetsReached,
    targets_reached,
)

__all__ = [
    "COLUMNS",
    "CONTACT_THRESHOLD",
    "DEFAULT_DENSITY_PER_M2",
    "DEFAULT_MARGIN",
    "DEFAULT_RESOLUTION",
    "DEFAULT_SIGMA_FRAMES",
    "DEFAULT_VOXEL_PITCH",
    "EVAL_FRAMES",
    "FOOT_CONTACT_HEIGHT",
    "FOOT_SKATING_VELOCITY",
    "GRASP_HOLD_S",
    "SUPPORT_TOLERANCE",
    "TARGET_RADIUS",
    "TARGET_WINDOW_S",
    "Box",
    "Capsule",
    "ConvexPiece",
    "FclBroadPhase",
    "GeomSurfaceSamples",
    "GroundDistance",
    "Interpenetration",
    "MeshShape",
    "ObjectSDF",
    "Sphere",
    "TargetsReached",
    "approach_frames",
    "as_hand_shapes",
    "contact_ratio",
    "foot_skating",
    "gaussian_smooth",
    "grasp_success_from_track",
    "grid_reach",
    "ground_distance",
    "interpenetration",
    "lowest_heights",
    "lowest_point_track",
    "lowest_points",
    "make_sign_continuous",
    "manipulation_frames",
    "mean_interpenetration",
    "metrics_table_json",
    "metrics_table_markdown",
    "posed_points",
    "sample_geom_surface_points",
    "shapes_from_mujoco",
    "signed_distance",
    "smooth_axis_angle",
    "smooth_quaternions",
    "targets_reached",
    "winding_number",
    "write_metrics_table",
]
