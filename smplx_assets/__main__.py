"""Command line: write model files, describe the humanoid, list and inspect objects.

Usage::

    python -m smplx_assets write OUT_DIR [--variant full|body|hand|all] [--height 1.70]
                                 [--smplx-model SMPLX_NEUTRAL.npz [--betas B ...]]
                                 [--object NAME_OR_MESH]
    python -m smplx_assets info [--variant full] [--height 1.70]
    python -m smplx_assets objects list
    python -m smplx_assets objects info NAME_OR_MESH [--scale S]

``write`` produces, Menagerie-style, one model file per variant
(``hoi_humanoid_<variant>.xml``) and a ``scene_<variant>.xml`` that includes it (floor,
light, and with ``--object`` a table and the object, its meshes copied under ``assets/``).
Open them in MuJoCo's viewer: ``python -m mujoco.viewer --mjcf OUT_DIR/scene_full.xml``.
Files are written atomically. A model built from a user's SMPL-X file is derived from
licensed data: keep it private, do not redistribute it.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

import mujoco
import numpy as np

from smplx_assets.common.cli import add_command, make_parser
from smplx_assets.common.io import write_text
from smplx_assets.humanoid.body import DEFAULT_HEIGHT, BodySpec, neutral_body
from smplx_assets.humanoid.mjcf import VARIANTS, humanoid_mjcf, to_xml
from smplx_assets.scene import SceneConfig, scene_mjcf


def _body(args: argparse.Namespace) -> BodySpec:
    if getattr(args, "smplx_model", None):
        from smplx_assets.smplx.importer import body_from_smplx

        betas = np.asarray(args.betas, dtype=float) if args.betas else None
        return body_from_smplx(args.smplx_model, betas)
    return neutral_body(args.height)


def write_models(
    out_dir: Path, body: BodySpec, variants: tuple[str, ...], object_spec: str | None = None
) -> list[Path]:
    """Write ``hoi_humanoid_<variant>.xml`` + ``scene_<variant>.xml`` for each variant.

    Returns:
        The paths written, each checked to compile.
    """
    obj = None
    if object_spec:
        from smplx_assets.objects.library import load_object

        obj = load_object(object_spec)
    written: list[Path] = []
    for variant in variants:
        model_file = out_dir / f"hoi_humanoid_{variant}.xml"
        write_text(model_file, to_xml(humanoid_mjcf(body, variant)))
        use_obj = obj if variant == "full" else None
        cfg = SceneConfig(variant=variant, body=body, object=use_obj, floor=variant != "hand")
        scene = scene_mjcf(cfg, include=model_file.name)
        for mesh in scene.iter("mesh"):  # copy object meshes next to the model
            src = Path(mesh.get("file", ""))
            dst = out_dir / "assets" / f"{mesh.get('name')}{src.suffix}"
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, dst)
            mesh.set("file", str(dst.relative_to(out_dir)))
        scene_file = out_dir / f"scene_{variant}.xml"
        write_text(scene_file, to_xml(scene))
        mujoco.MjModel.from_xml_path(str(scene_file))  # must compile
        written += [model_file, scene_file]
    return written


def describe_model(body: BodySpec, variant: str) -> dict:
    """Counts and masses of a variant (what ``info`` prints)."""
    from smplx_assets.humanoid.mjcf import compile_model

    m = compile_model(humanoid_mjcf(body, variant))
    masses = body.segment_masses()
    return {
        "variant": variant,
        "source": body.source,
        "bodies": m.nbody - 1 - (1 if variant == "hand" else 0),
        "actuators": m.nu,
        "dof": m.nv,
        "total_mass_kg": round(float(m.body_subtreemass[0]), 3),
        "timestep_s": m.opt.timestep,
        "segment_mass_kg": {k: round(v, 3) for k, v in masses.items()},
    }


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``python -m smplx_assets``."""
    p = make_parser("python -m smplx_assets", __doc__)
    sub = p.add_subparsers(dest="cmd", required=True, help="command")
    w = add_command(sub, "write", "write MJCF model and scene files")
    w.add_argument("out_dir", type=Path, help="folder for the model and scene files")
    w.add_argument("--variant", default="all", choices=(*VARIANTS, "all"), help="model variant(s)")
    w.add_argument("--object", default=None, help="object for the full scene (name or mesh)")
    info = add_command(sub, "info", "counts and masses")
    for sp in (w, info):
        sp.add_argument("--height", type=float, default=DEFAULT_HEIGHT, help="body height (m)")
        sp.add_argument(
            "--smplx-model",
            type=Path,
            default=None,
            help="your own SMPL-X .npz model file (licensed; keep the output private)",
        )
        sp.add_argument(
            "--betas",
            type=float,
            nargs="*",
            default=None,
            help="SMPL-X shape coefficients (with --smplx-model)",
        )
    info.add_argument("--variant", default="full", choices=VARIANTS, help="model variant")
    o = add_command(sub, "objects", "the object library")
    osub = o.add_subparsers(dest="ocmd", required=True, help="objects command")
    add_command(osub, "list", "names of the library objects")
    oi = add_command(osub, "info", "size, mass and pieces of one object")
    oi.add_argument("name", help="library name or mesh path (.obj/.stl/.ply)")
    oi.add_argument(
        "--scale",
        type=float,
        default=None,
        help="multiplier on the mesh file's units (default: the library's scale; 1 for files)",
    )
    return p


def main(argv: list[str] | None = None) -> int:
    """CLI entry point."""
    args = build_parser().parse_args(argv)

    try:
        if args.cmd == "write":
            variants = VARIANTS if args.variant == "all" else (args.variant,)
            for path in write_models(args.out_dir, _body(args), variants, args.object):
                print(path)
        elif args.cmd == "info":
            print(json.dumps(describe_model(_body(args), args.variant), indent=2))
        else:
            from smplx_assets.objects.library import describe, list_objects, load_object

            if args.ocmd == "list":
                print("\n".join(list_objects()))
            else:
                asset = load_object(args.name, scale=args.scale)
                print(json.dumps(describe(asset), indent=2, default=str))
    except ValueError as err:  # bad input: a clear message, no traceback
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
