"""Reference hand poses from grasp synergies (open defaults, no licensed data).

Each pose sets hinge angles (rad) of the 16 right-hand joints by name; unnamed hinges are 0.
The poses follow the grasp taxonomy of Feix et al. (2016) in spirit: open hand, relaxed,
power (cylindrical), spherical, hook, pinch (index-thumb), tripod (index, middle, thumb)
and lateral (thumb on the side of the index). They seed the hand prior's initial states;
the motion library builds finger clips with transitions between them.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Final

import numpy as np

_FINGERS: Final = ("index", "middle", "pinky", "ring")


def _flex(fingers, k1: float, k2: float, k3: float, spread: float = 0.0) -> dict[str, float]:
    out: dict[str, float] = {}
    for f in fingers:
        out[f"right_{f}1_z"] = k1
        out[f"right_{f}2_z"] = k2
        out[f"right_{f}3_z"] = k3
        if spread:
            out[f"right_{f}1_y"] = spread * {"index": 1, "middle": 0.3, "ring": -0.3,
                                             "pinky": -1}[f]  # fmt: skip
    return out


def _thumb(a: float, b: float, c: float, d: float = 0.0) -> dict[str, float]:
    return {"right_thumb1_x": a, "right_thumb1_z": b, "right_thumb2_x": c,
            "right_thumb3_x": c, "right_thumb2_z": d}  # fmt: skip


SYNERGY_POSES: Final = MappingProxyType(
    {
        "open": {},
        "relaxed": {**_flex(_FINGERS, 0.3, 0.3, 0.2), **_thumb(0.2, 0.1, 0.2)},
        "power": {**_flex(_FINGERS, 1.2, 1.3, 0.8), **_thumb(0.6, 0.5, 0.7, 0.3)},
        "spherical": {**_flex(_FINGERS, 0.7, 0.8, 0.5, spread=0.25), **_thumb(0.6, 0.4, 0.4)},
        "hook": {**_flex(_FINGERS, 0.1, 1.5, 1.1), **_thumb(0.0, 0.0, 0.0)},
        "pinch": {
            **_flex(("index",), 0.8, 0.8, 0.4),
            **_flex(("middle", "ring", "pinky"), 0.3, 0.3, 0.2),
            **_thumb(0.7, 0.5, 0.5, 0.2),
        },
        "tripod": {
            **_flex(("index", "middle"), 0.8, 0.7, 0.4),
            **_flex(("ring", "pinky"), 0.6, 0.6, 0.4),
            **_thumb(0.7, 0.5, 0.5, 0.2),
        },
        "lateral": {**_flex(_FINGERS, 1.1, 1.2, 0.7), **_thumb(-0.2, 0.2, 0.4)},
    }
)
"""Named synergy poses: hinge name -> angle (rad)."""


def synergy_matrix(actuator_names: tuple[str, ...]) -> np.ndarray:
    """``(len(SYNERGY_POSES), len(actuator_names))`` hinge angles in actuator order."""
    return np.array([[pose.get(n, 0.0) for n in actuator_names] for pose in SYNERGY_POSES.values()])
