"""The hand-object policy's ablation (``python -m hoi_agents.ablate hoi``; paper Tab. 3 and ours).

The variants (``hoi_agents/training/presets/ablations/hoi.yaml``) are trained with the HOI
trainer (:func:`~hoi_agents.hierarchical.trainer.run_hoi_training`, resumed with
:func:`~hoi_agents.hierarchical.trainer.resume_hoi_training`) and scored by the HOI report
(:func:`~hoi_agents.hierarchical.report.build_report`) on their newest checkpoint (a HOI run
keeps no best one). A variant's row holds the policy's figures averaged over the report's
objects (the per-object ones beside them in the JSON), the run's steps and its training
throughput; the zero and random joint-space rows come once per distinct
:func:`~hoi_agents.hierarchical.report.baseline_env` setting.

The runner (run reuse, scoring cache, tables) is :mod:`hoi_agents.training.ablation_runner`;
the budget default is the priors' (:data:`hoi_agents.cli.ablate.DEFAULT_STEPS`, 300k): ~300
PPO updates of ``hoi_cpu`` (1024 samples each) as of the cpu priors, about 15 min per variant
at its 330 samples/s, a tenth of the preset's 3 M steps. At that budget (as at the shipped
policy's 1.64 M steps: 1 stage-1 grasp in 40 held-out episodes) the grasp rates stay near
zero, so episode length and TTR rank the variants, as episode length ranks the body prior's
at the same budget. The two-stage variants stay in stage 1 (stage 2 starts at 2 M steps, or
once half of the training episodes grasp: 7 % at 1.64 M), so only ``single_stage`` trains on
a free object.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hoi_agents.hierarchical.report import DEFAULT_EPISODES, DEFAULT_OBJECTS, build_report
from hoi_agents.hierarchical.trainer import resume_hoi_training, run_hoi_training
from hoi_agents.training.ablation_runner import AblationKind, Column
from hoi_agents.training.checkpoint import latest_checkpoint
from hoi_agents.training.hoi_config import HOI_KIND, HOIRunConfig
from hoi_envs.util.io import json_safe
from smplx_assets.objects.sources import list_objects

FIGURES: tuple[Column, ...] = (
    ("stage1_grasp_rate", "stage-1 grasp", ".2f"),
    ("grasp_success_rate", "grasp success", ".2f"),
    ("ttr", "TTR", ".2f"),
    ("episode_s", "episode (s)", ".1f"),
)
"""The report's figures in the table (the policy's or a baseline's mean over the objects)."""
RUN_COLUMNS: tuple[Column, ...] = (
    ("steps", "steps", "d"),
    ("train_samples_per_s", "train samples/s", ".0f"),
)
"""The run's columns: the scored checkpoint's step and the training throughput."""
BASELINES = ("zero", "random")
"""The report's joint-space baselines (no policy, no priors), one pair per env setting."""


def check_objects(objects: Sequence[str]) -> tuple[str, ...]:
    """``objects`` as a tuple, each a library object or an existing mesh path.

    Raises:
        ValueError: No objects, a repeated one, or one that is neither (the message names it).
    """
    if not objects:
        raise ValueError("need at least one object")
    repeated = sorted({o for o in objects if list(objects).count(o) > 1})
    if repeated:
        raise ValueError(f"objects repeat: {', '.join(repeated)}")
    library = set(list_objects())
    unknown = [o for o in objects if o not in library and not Path(o).exists()]
    if unknown:
        raise ValueError(
            f"unknown object {', '.join(map(repr, unknown))}: neither a library object "
            "(python -m smplx_assets objects list) nor a mesh path"
        )
    return tuple(objects)


class HOIAblation(AblationKind):
    """The hand-object policy's ablation: the HOI trainer, scored by the HOI report.

    Args:
        objects: Objects of the report (None: its defaults, :data:`DEFAULT_OBJECTS`).
        episodes: Held-out episodes per object and stage (None: :data:`DEFAULT_EPISODES`).

    Raises:
        ValueError: An unknown or repeated object, or ``episodes`` < 1.
    """

    kind = HOI_KIND
    title = "hand-object policy"
    columns = (*FIGURES, *RUN_COLUMNS)
    baseline_actors = BASELINES
    baseline_note = (
        "`zero [V]` / `random [V]`: the report's joint-space baselines (no policy, no priors) "
        "in the env of variant V as the report runs it (plain standing start), one pair per "
        "distinct setting of env kwargs, task-reward overrides and decision rate."
    )

    def __init__(self, objects: Sequence[str] | None = None, episodes: int | None = None) -> None:
        self.objects = check_objects(DEFAULT_OBJECTS if objects is None else objects)
        self.episodes = DEFAULT_EPISODES if episodes is None else episodes
        if self.episodes < 1:
            raise ValueError(f"need episodes >= 1, got {self.episodes}")

    def setup(self) -> dict[str, Any]:
        """Report objects and episodes."""
        return {"objects": list(self.objects), "episodes": self.episodes}

    def new_run(self, cfg: HOIRunConfig, runs_root: Path, progress_bar: bool) -> Path:
        """A new HOI run (:func:`run_hoi_training`)."""
        return run_hoi_training(cfg, runs_root, progress_bar=progress_bar)[1]

    def resume(self, run_dir: Path, progress_bar: bool) -> None:
        """:func:`resume_hoi_training` (its recorded stage included)."""
        resume_hoi_training(run_dir, progress_bar=progress_bar)

    def scored_checkpoint(self, run_dir: Path) -> Path:
        """The newest checkpoint (the one the report's :class:`HOIPolicy` loads)."""
        return latest_checkpoint(run_dir)

    def score(self, run_dir: Path) -> dict[str, Any]:
        """The HOI report of the run over :attr:`objects`."""
        return json_safe(build_report(run_dir, self.objects, self.episodes))

    def row(self, report: dict[str, Any]) -> dict[str, Any]:
        """The policy's mean figures, steps, training samples/s and the figures per object."""
        per_object = {
            obj: figures.get("policy", figures)  # an object the env cannot build: its error
            for obj, figures in report["per_object"].items()
        }
        return {
            **self.baseline_figures(report, "policy"),
            "steps": report["num_timesteps"],
            "train_samples_per_s": report["train_samples_per_s"],
            "per_object": per_object,
        }

    def baseline_figures(self, report: dict[str, Any], actor: str) -> dict[str, Any]:
        """An actor's figures, mean over the objects (``report["overall"]``)."""
        overall = report["overall"][actor]
        return {key: overall.get(key) for key, _, _ in FIGURES}

    def baseline_env(self, cfg: HOIRunConfig, report: dict[str, Any]) -> dict[str, Any]:
        """:func:`~hoi_agents.hierarchical.report.baseline_env`, recorded in the report."""
        return report["baseline_env"]

    def scored_by(self, setup: dict[str, Any]) -> str:
        """The HOI report on the newest checkpoint, over the objects."""
        return (
            "scored by `python -m hoi_agents.hierarchical.report` on its newest checkpoint "
            f"(`--objects {' '.join(setup['objects'])} --episodes {setup['episodes']}`, "
            "episodes per object and stage, from the plain standing start): the policy's "
            "figures, mean over the objects (per object in the .json)."
        )
