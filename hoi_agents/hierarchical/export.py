"""Package a HOI run as a self-contained policy folder (what ``pretrained/hoi_cpu`` is).

Usage::

    python -m hoi_agents.hierarchical.export RUN_DIR DEST

``DEST`` (created; must not exist) receives the run's newest checkpoint as
``checkpoint.zip`` (without the optimiser state: a policy folder is for acting; a run is
resumed from its own folder), the frozen priors it was trained on as ``priors/body.zip`` and
``priors/hand.zip`` (a policy only works with the exact priors it was trained with, so it
carries them), ``config.yaml`` pointing at those copies (and without the run's
``init_from``: the folder depends on nothing outside it), ``priors.json`` (where the priors
came from, sha256, and the warm start's source if the run had one), and the run's
``learning_curves.png`` and ``stages.json`` when present, and the grasp references of the
run's library objects as ``references/<object>.npz``, as this machine's cache holds them (the ones
the run trained on when it trained here: synthesis depends on the MuJoCo release, and a
loaded policy acts on the references it carries).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import shutil
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hoi_agents.hierarchical.rollout import reference_file
from hoi_agents.hierarchical.trainer import load_hoi_run_config
from hoi_agents.training.checkpoint import latest_checkpoint
from hoi_agents.training.config_files import dump_config
from hoi_agents.training.prior import resolve_checkpoint
from hoi_envs.envs.full_body_grasp import DEFAULT_OBJECT
from hoi_envs.grasp.cache import load_grasps
from hoi_envs.grasp.reference import save_references
from hoi_envs.util.cli import make_parser

PRIORS_SUBDIR = "priors"


def _relative(path: Path) -> str:
    """``path`` relative to the working directory when inside it (no absolute paths)."""
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def prior_checkpoint(spec: str, run_dir: Path) -> Path:
    """The checkpoint file a prior spec of a run's config names (the one the run loaded)."""
    from hoi_agents.hierarchical.rollout import resolve_prior_spec

    return resolve_checkpoint(resolve_prior_spec(spec, run_dir))


def _save_for_inference(ckpt: Path, dest: Path) -> None:
    """Copy of a checkpoint with a fresh optimiser (its state is 2/3 of the file)."""
    from hoi_agents.hierarchical.hoi_model import load_hoi_model

    model = load_hoi_model(ckpt)
    opt = model.policy.optimizer
    model.policy.optimizer = type(opt)(model.policy.parameters(), **opt.defaults)
    model.save(dest)


def export_policy(run_dir: str | Path, dest: str | Path) -> dict[str, Any]:
    """Write the policy folder ``dest`` from ``run_dir`` (module docstring).

    Raises:
        FileExistsError: ``dest`` exists (an earlier export is never overwritten).
        ValueError: ``run_dir`` is not a HOI run.
    """
    run_dir, dest = Path(run_dir), Path(dest)
    cfg = load_hoi_run_config(run_dir)
    ckpt = latest_checkpoint(run_dir)
    tmp = dest.with_name(f".{dest.name}.tmp")
    if dest.exists():
        raise FileExistsError(f"{dest} exists; export into a new folder")
    shutil.rmtree(tmp, ignore_errors=True)
    (tmp / PRIORS_SUBDIR).mkdir(parents=True)
    _save_for_inference(ckpt, tmp / "checkpoint.zip")
    info: dict[str, Any] = {"run": _relative(run_dir), "checkpoint": ckpt.name}
    for kind, spec in (("body", cfg.body_prior), ("hand", cfg.hand_prior)):
        src = prior_checkpoint(spec, run_dir)
        shutil.copyfile(src, tmp / PRIORS_SUBDIR / f"{kind}.zip")
        info[f"{kind}_prior"] = {"source": _relative(src), "sha256": _sha256(src)}
    if cfg.init_from:
        # The folder stands alone: the warm start's source is provenance, not a dependency.
        info["init_from"] = _relative(Path(cfg.init_from))
    shipped = cfg.replace(body_prior=f"{PRIORS_SUBDIR}/body.zip",
                          hand_prior=f"{PRIORS_SUBDIR}/hand.zip", init_from="")  # fmt: skip
    dump_config(shipped, tmp / "config.yaml")
    objects = list(cfg.objects) or [str(cfg.env.kwargs.get("object_name", DEFAULT_OBJECT))]
    info["references"] = []
    for name in objects:
        path = reference_file(tmp, name)
        if path is None:  # a user's mesh: its references stay in the cache
            continue
        path.parent.mkdir(exist_ok=True)
        save_references(path, load_grasps(name))
        info["references"].append(path.relative_to(tmp).as_posix())
    for name in ("learning_curves.png", "stages.json"):
        if (run_dir / name).is_file():
            shutil.copyfile(run_dir / name, tmp / name)
    (tmp / "priors.json").write_text(json.dumps(info, indent=2))
    tmp.rename(dest)
    return info


def build_parser() -> argparse.ArgumentParser:
    """The ``python -m hoi_agents.hierarchical.export`` argument parser."""
    p = make_parser("python -m hoi_agents.hierarchical.export", __doc__)
    p.add_argument("run", type=Path, help="HOI run folder (its newest checkpoint is exported)")
    p.add_argument("dest", type=Path, help="new policy folder (must not exist)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """CLI entry point."""
    args = build_parser().parse_args(argv)
    try:
        info = export_policy(args.run, args.dest)
    except (ValueError, FileNotFoundError, FileExistsError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(info, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
