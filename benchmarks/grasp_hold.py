"""Which contact model keeps grasped objects in the hand, and what its physics costs.

For each contact model of :data:`smplx_assets.contact.CONTACT_MODELS` (``legacy`` is the
baseline): the hold report of :func:`hoi_envs.grasp.hold_library.hold_report` (the static,
carry and shake checks of :mod:`hoi_envs.grasp.hold` on every reference the model's
synthesis gives each object: ``static_share``, ``carry_share``, ``shake_share``,
``median_penetration_mm``, the objects without references), and ``cost_ratio``: CPU time per
``mj_step`` of the model over legacy's, measured in this run on the same scenes:

* ``hand_held``: the detached-hand model of each of the first :data:`COST_OBJECTS` objects
  with legacy references, the hand placed by the first of them, settled and the object
  released under gravity (the static check's state), :data:`COST_STEPS` steps per round,
  the models interleaved over :data:`COST_ROUNDS` rounds;
* ``scene``: the full scene (``build_scene(SceneConfig(object=obj, contact=name))``) of the
  same objects, timed by ``sim_step.measure`` (2 s episodes from the standing start with the
  zero control plus its small smooth noise, the models interleaved).

Objects: the library's primitives and named meshes and the first 30 random meshes
(:func:`~hoi_envs.grasp.hold_library.library_objects`); ``--quick`` or ``HOI_BENCH_QUICK=1``:
:data:`QUICK_OBJECTS` and 3 random meshes; ``--objects a,b`` or ``--random N`` choose others.

Prints JSON. ``python benchmarks/grasp_hold.py [--quick] [--objects a,b] [--random N]
[--rows]`` (``--rows`` adds every reference's figures).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import mujoco
import numpy as np
from sim_step import measure

from hoi_envs.grasp.cache import load_grasps
from hoi_envs.grasp.hand_sim import synthesis_model
from hoi_envs.grasp.hold import RELEASE_SETTLE_S, in_air, release
from hoi_envs.grasp.hold_library import (
    DEFAULT_N_RANDOM,
    ObjectHold,
    hold_objects,
    hold_report,
    library_objects,
)
from smplx_assets.contact import CONTACT_MODELS
from smplx_assets.humanoid.body import neutral_body
from smplx_assets.objects.library import load_object
from smplx_assets.scene import SceneConfig, build_scene

BASELINE = "legacy"
"""The contact model the others are compared with."""
QUICK_OBJECTS = ("box", "cylinder", "sphere", "mug_procedural")
"""Named objects of the quick set."""
QUICK_RANDOM = 3
"""Random meshes of the quick set."""
COST_OBJECTS = 4
"""Objects the cost is measured on (the first ones with legacy references)."""
COST_STEPS = 240
"""Steps (2 s) of the held object per model, object and round."""
COST_ROUNDS = 3
"""Interleaved rounds of the hand-held cost."""
SCENE_SECONDS = 1.0
"""Stepping time per model and object for the scene cost (``sim_step.measure``)."""


def _hand_held_us(objects: list[str], models: list[str]) -> dict[str, float]:
    """CPU us per ``mj_step`` of the detached hand holding each object, per model."""
    body = neutral_body()
    cases = []
    for name in objects:
        obj = load_object(name)
        ref = load_grasps(obj, contact=BASELINE)[0]
        cases.append((ref, {k: synthesis_model(obj, body, k) for k in models}))
    cpu = dict.fromkeys(models, 0.0)
    steps = dict.fromkeys(models, 0)
    for _ in range(COST_ROUNDS):
        for ref, sims in cases:
            for k, sim in sims.items():
                with in_air(sim):
                    release(sim, ref, RELEASE_SETTLE_S)
                    m, d = sim.model, sim.data
                    for _ in range(COST_STEPS):
                        t0 = time.process_time()
                        mujoco.mj_step(m, d)
                        cpu[k] += time.process_time() - t0
                    steps[k] += COST_STEPS
    return {k: 1e6 * cpu[k] / steps[k] for k in models}


def _scene_us(objects: list[str], models: list[str]) -> dict[str, float]:
    """CPU us per ``mj_step`` of the full scene with each object, per model (mean of objects)."""
    body = neutral_body()
    per = {k: [] for k in models}
    for name in objects:
        obj = load_object(name)
        scenes = {k: build_scene(SceneConfig(body=body, object=obj, contact=k)) for k in models}
        for k, res in measure(scenes, SCENE_SECONDS).items():
            per[k].append(res["us_per_step"])
    return {k: float(np.mean(v)) for k, v in per.items()}


def _progress(model: str):
    def report(o: ObjectHold) -> None:
        held = sum(r.static.held and r.carry.held and r.shake.held for r in o.results)
        extra = f" ({o.error})" if o.error else ""
        print(f"{model}: {o.object_name}: {held}/{len(o.results)} held{extra}", file=sys.stderr)

    return report


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--quick", action="store_true", help="the quick set (also HOI_BENCH_QUICK=1)")
    p.add_argument("--objects", help="comma-separated objects instead of the library set")
    p.add_argument("--random", type=int, help=f"random meshes (default {DEFAULT_N_RANDOM})")
    p.add_argument("--rows", action="store_true", help="add every reference's figures")
    args = p.parse_args()
    quick = args.quick or os.environ.get("HOI_BENCH_QUICK") == "1"
    if args.objects:
        objects = args.objects.split(",")
    elif quick:
        n = QUICK_RANDOM if args.random is None else args.random
        objects = [*QUICK_OBJECTS, *library_objects(n)[-n:]] if n else list(QUICK_OBJECTS)
    else:
        objects = library_objects(DEFAULT_N_RANDOM if args.random is None else args.random)
    models = [BASELINE, *(k for k in CONTACT_MODELS if k != BASELINE)]
    reports = {}
    for k in models:
        t0 = time.perf_counter()
        rep = hold_report(hold_objects(objects, k, progress=_progress(k)), k)
        rep["wall_s"] = time.perf_counter() - t0
        if not args.rows:
            rep.pop("rows")
        per_object = rep.pop("objects")
        rep["references_per_object"] = {o["object"]: o["n_references"] for o in per_object}
        rep["errors"] = {o["object"]: o["error"] for o in per_object if o["error"]}
        reports[k] = rep
    with_refs = [o for o, n in reports[BASELINE]["references_per_object"].items() if n]
    cost_objects = with_refs[:COST_OBJECTS]
    hand = _hand_held_us(cost_objects, models)
    scene = _scene_us(cost_objects, models)
    for k in models:
        reports[k]["us_per_step"] = {"hand_held": hand[k], "scene": scene[k]}
        reports[k]["cost_ratio"] = {
            "hand_held": hand[k] / hand[BASELINE],
            "scene": scene[k] / scene[BASELINE],
        }
    print(
        json.dumps(
            {
                "benchmark": "grasp_hold",
                "mujoco": mujoco.__version__,
                "baseline": BASELINE,
                "load_avg_1min": os.getloadavg()[0],
                "objects": objects,
                "cost_objects": cost_objects,
                "models": reports,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
