"""Wall time of the full evaluation (all metrics + grasp test) of 10 generated motions.

Each motion is 90 frames (3 s at 30 Hz) of the humanoid standing and reaching towards the
mug on the table: the right arm swings forward and down towards the object with a
per-motion reach amount, the fingers close over the last second. The mug stands still with
its centre 2-7 cm below the final palm position (deeper for later motions), so the hand
touches or penetrates it in some motions and not in others. Timed: one cold
``MotionEvaluator`` (models, surface samples, the SDF from its disk cache or built) and
the evaluation of the 10 motions, raw and with Gaussian smoothing. Prints JSON with the
times and the mean metric values: ``python benchmarks/evaluation_time.py``.
"""

from __future__ import annotations

import json
import time

import numpy as np

from hoi_envs.metrics.aggregation import aggregate
from hoi_envs.metrics.protocol import MotionEvaluator
from hoi_envs.motion.export import record_from_qpos
from smplx_assets.objects.library import load_object

N_MOTIONS = 10
N_FRAMES = 90
FPS = 30.0


def reaching_qpos(evaluator: MotionEvaluator, reach: float) -> np.ndarray:
    """``(N_FRAMES, nq)`` standing + reaching states of the evaluation scene."""
    m = evaluator.model
    q = np.tile(m.qpos0, (N_FRAMES, 1))
    s = 0.5 - 0.5 * np.cos(np.pi * np.clip(np.arange(N_FRAMES) / 60.0, 0.0, 1.0))  # 0 -> 1
    close = np.clip((np.arange(N_FRAMES) - 60) / 30.0, 0.0, 1.0)

    def hinge(name: str, values: np.ndarray) -> None:
        adr = m.joint(name).qposadr[0]
        lo, hi = m.joint(name).range
        q[:, adr] = np.clip(values, lo, hi)

    hinge("left_shoulder_z", -1.25 * np.ones(N_FRAMES))
    hinge("right_shoulder_z", 1.25 - 0.1 * s)
    hinge("right_shoulder_y", reach * 1.3 * s)
    hinge("right_elbow_y", 0.5 * s)
    hinge("spine2_x", 0.25 * reach * s)
    for f in ("index", "middle", "ring", "pinky"):
        for k in (1, 2, 3):
            hinge(f"right_{f}{k}_z", 0.9 * close)
    # The mug, still, below the final palm position.
    import mujoco

    d = mujoco.MjData(m)
    d.qpos[:] = q[-1]
    mujoco.mj_kinematics(m, d)
    palm = d.geom_xpos[m.geom("right_wrist_geom0").id]
    adr = m.joint("object_root").qposadr[0]
    centre = 0.5 * (evaluator.obj.bounds[0] + evaluator.obj.bounds[1])
    q[:, adr : adr + 3] = palm - centre - [0.0, 0.0, 0.07 - 0.1 * (reach - 0.6)]
    q[:, adr + 3 : adr + 7] = [1.0, 0.0, 0.0, 0.0]
    return q


def main() -> None:
    t0 = time.perf_counter()
    evaluator = MotionEvaluator(load_object("mug"))
    setup_s = time.perf_counter() - t0
    reaches = np.linspace(0.6, 1.1, N_MOTIONS)
    records = [
        record_from_qpos(reaching_qpos(evaluator, r), evaluator.model,
                         evaluator.body.smplx_pelvis, FPS, object_name="mug")
        for r in reaches
    ]  # fmt: skip
    t1 = time.perf_counter()
    raw = [evaluator.evaluate(r) for r in records]
    raw_s = time.perf_counter() - t1
    t2 = time.perf_counter()
    smooth = [evaluator.evaluate(r, smooth_sigma=2.0) for r in records]
    smooth_s = time.perf_counter() - t2
    agg = aggregate(raw)
    print(json.dumps({
        "motions": N_MOTIONS,
        "frames_per_motion": N_FRAMES,
        "evaluator_setup_s": setup_s,
        "evaluate_10_raw_s": raw_s,
        "evaluate_10_smoothed_s": smooth_s,
        "per_motion_ms": 1e3 * raw_s / N_MOTIONS,
        "total_wall_s": time.perf_counter() - t0,
        "mean_metrics_raw": agg,
        "mean_metrics_smoothed": aggregate(smooth),
        "first_contact_frames": [r["info"]["first_contact_frame"] for r in raw],
        "grasp_success": [r["info"]["grasp"]["success"] for r in raw],
    }, indent=2, default=float))  # fmt: skip


if __name__ == "__main__":
    main()
