"""One definition per task metric, used everywhere.

Grasp success (lifted off the table and held 0.5 s), TTR (manipulation targets reached over
those given) and the target counts of one episode must read the same in the env's own grasp
status, the rollout's track, the synthesis output (``metrics.json``'s ``rollout`` and
``paper_metrics`` blocks), the evaluation CLI (``python -m hoi_agents.evaluate --policy``)
and the hand-object report. The shipped policy on its library objects gives episodes that
lift and carry and episodes that do not.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from hoi_agents.cli.evaluate import main as evaluate_main
from hoi_agents.cli.synthesize import synthesize
from hoi_agents.hierarchical.report import evaluate_object
from hoi_agents.hierarchical.rollout import SHIPPED_POLICY, HOIPolicy, rollout


def _same(a: float | None, b: float | None) -> bool:
    """Equal figures, where None (JSON) and NaN both mean "undefined"."""
    a = float("nan") if a is None else float(a)
    b = float("nan") if b is None else float(b)
    return (math.isnan(a) and math.isnan(b)) or a == pytest.approx(b, abs=1e-12)


def _check_agreement(object_name: str, seed: int, episodes: int, tmp_path) -> list[dict]:
    pol = HOIPolicy(SHIPPED_POLICY)
    env = pol.make_env(object_name=object_name, stage=2)
    try:
        runs = [rollout(env, pol, seed + k) for k in range(episodes)]
    finally:
        env.close()
    summaries = []
    for k, run in enumerate(runs):
        # the env's per-frame hold count and the recorded track's rule
        assert run.held_grasp_success() == run.grasp_success, f"episode {seed + k}"
        s = run.summary()
        res = run.targets_reached()
        assert s["ttr"] == res.ttr and s["targets_reached"] == res.n_success
        assert s["targets"] == len(run.wrist_targets) - 1 == res.n_targets
        summaries.append(s)

    # the synthesis output: the rollout block and the paper-metrics block
    for k, s in enumerate(summaries):
        _, metrics = synthesize(object_name, tmp_path / f"synth_{k}", seed=seed + k,
                                render=False, progress_bar=False)  # fmt: skip
        r, paper = metrics["rollout"], metrics["paper_metrics"]
        for key in ("grasp_success", "ttr", "targets_reached", "targets", "stage1_grasp"):
            assert _same(r[key], s[key]), (object_name, seed + k, key, r[key], s[key])
        assert paper["approach"]["success"] == float(s["grasp_success"])
        assert paper["info"]["grasp"]["method"] == "simulation"
        assert _same(paper["manipulation"]["ttr"], s["ttr"])
        reached = paper["info"]["targets_reached"]
        assert (reached["reached"], reached["given"]) == (s["targets_reached"], s["targets"])

    # the evaluation CLI on the policy folder
    out = tmp_path / "eval"
    argv = ["--policy", str(SHIPPED_POLICY), "--object", object_name, "--seed", str(seed),
            "--episodes", str(episodes), "--out", str(out)]  # fmt: skip
    assert evaluate_main(argv) == 0
    doc = json.loads((out / "metrics.json").read_text())
    (result,) = doc["results"].values()
    for k, s in enumerate(summaries):
        motion = result["per_motion"][k]
        assert motion["approach"]["success"] == float(s["grasp_success"])
        assert _same(motion["manipulation"]["ttr"], s["ttr"])
        for key in ("grasp_success", "ttr", "targets_reached", "targets"):
            assert _same(doc["source"]["rollouts"][k][key], s[key])

    # the hand-object report's policy row
    row = evaluate_object(pol, object_name, episodes, seed)["policy"]
    assert row["grasp_success_rate"] == pytest.approx(
        np.mean([s["grasp_success"] for s in summaries])
    )
    assert _same(row["ttr"], float(np.nanmean([np.nan if s["ttr"] is None else s["ttr"]
                                               for s in summaries])))  # fmt: skip
    return summaries


@pytest.mark.parametrize(("object_name", "seed"), [("box", 10002), ("cylinder", 10000)])
def test_every_place_gives_the_same_grasp_success_and_ttr(object_name, seed, tmp_path):
    _check_agreement(object_name, seed, 2, tmp_path)


@pytest.mark.slow
def test_twenty_episodes_agree_in_every_place(tmp_path):
    summaries = [
        *_check_agreement("box", 10000, 10, tmp_path / "box"),
        *_check_agreement("mug_procedural", 10000, 10, tmp_path / "mug"),
    ]
    successes = [s["grasp_success"] for s in summaries]
    assert len(summaries) == 20 and any(successes)  # episodes that lift are among them
