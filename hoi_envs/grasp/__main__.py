"""Command line of the grasp references.

Usage::

    python -m hoi_envs.grasp verify OBJECT [--references FILE.npz] [--json OUT.json]
    python -m hoi_envs.grasp hold (OBJECT [OBJECT ...] | --library [--random N])
        [--contact NAME] [--json OUT.json]

``OBJECT`` is a library name or a mesh file (as ``load_object`` takes it). ``verify`` runs
both checks of :mod:`hoi_envs.grasp.verify` (the reference replayed on the free object, and
the hand closing on it from the grip's pre-shape, each followed by a 10 cm lift from the
table) on the object's synthesised references (cached; synthesised on first use) or on
``--references`` (an ``.npz`` of :func:`~hoi_envs.grasp.reference.save_references`, e.g.
imported GRAB references), prints one row per reference and, with ``--json``, writes them.
Exit status 2 on a bad object, reference file or output path, with a message naming it
(the output's folder is created).

``hold`` runs the three hold checks of :mod:`hoi_envs.grasp.hold` (static, carry, shake) on
the references of each object synthesised for the contact model ``--contact`` (a name of
:data:`~smplx_assets.contact.CONTACT_MODELS`, default the default model), or with
``--library`` on the library's primitives and named meshes and the first ``--random N``
random meshes (:func:`~hoi_envs.grasp.hold_library.library_objects`). It prints one row per
reference (an object without references gets one row saying why) and the JSON summary
(``static_share``, ``carry_share``, ``shake_share``, ``median_penetration_mm``, ...);
``--json`` writes the summary with the rows. Exit status 2 on an unknown object or contact
model or a bad ``--random``, with a message naming it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from hoi_envs.grasp.hold_library import DEFAULT_N_RANDOM, ObjectHold
from hoi_envs.grasp.verify import ReferenceCheck
from hoi_envs.util.cli import add_command, make_parser

if TYPE_CHECKING:
    from smplx_assets.objects.library import ObjectAsset

__all__ = ["format_hold_table", "format_table", "main"]


def format_table(checks: list[ReferenceCheck]) -> str:
    """The rows ``verify`` prints: per reference and check, held, rise, slip, push (cm)."""
    cols = ("reference", "grip", "check", "held", "rise", "slip", "push")
    head = "{:<34} {:<7} {:<7} {:<5} {:>6} {:>6} {:>6}".format(*cols)
    lines = [head, "-" * len(head)]
    for c in checks:
        for name in ("replay", "close"):
            r = getattr(c, name)
            cm = (100 * r.rise, 100 * r.slip, 100 * r.push)
            lines.append("{:<34} {:<7} {:<7} {:<5} {:6.1f} {:6.1f} {:6.1f}".format(
                c.approach, c.grip, name, str(r.held), *cm))  # fmt: skip
    n = len(checks)
    replay, close = sum(c.replay.held for c in checks), sum(c.close.held for c in checks)
    lines.append(f"held: replay {replay}/{n}, close {close}/{n} (rise, slip, push in cm)")
    return "\n".join(lines)


def format_hold_table(objects: list[ObjectHold]) -> str:
    """The rows ``hold`` prints: per reference and check, held and slip / penetration (mm)."""
    head = "{:<16} {:<34} {:<13} {:<13} {:<13}".format(
        "object", "reference", "static", "carry", "shake"
    )
    lines = [head, "-" * len(head)]
    for o in objects:
        if not o.results:
            lines.append(f"{o.object_name:<16} no references: {o.error}")
        for r in o.results:
            cells = []
            for c in (r.static, r.carry, r.shake):
                mark = "ok" if c.held else "DROP"
                cells.append(f"{mark:<4} {c.slip_mm:4.1f}/{c.penetration_mm:3.1f}")
            lines.append(f"{o.object_name:<16} {r.approach:<34} " + " ".join(
                f"{x:<13}" for x in cells))  # fmt: skip
    lines.append("per check: held (ok / DROP), slip / median fingertip penetration (mm)")
    return "\n".join(lines)


def _parser() -> argparse.ArgumentParser:
    p = make_parser("python -m hoi_envs.grasp", __doc__)
    sub = p.add_subparsers(dest="command", required=True)
    v = add_command(sub, "verify", "check that references lift the free object")
    v.add_argument("object", help="library object name or mesh file")
    v.add_argument("--references", type=Path, help=".npz of references (default: synthesised)")
    v.add_argument("--json", type=Path, help="also write the checks to this JSON file")
    h = add_command(sub, "hold", "check that references hold the object in the air")
    h.add_argument("objects", nargs="*", metavar="OBJECT", help="library names or mesh files")
    h.add_argument("--library", action="store_true", help="the library objects instead")
    h.add_argument(
        "--random",
        type=int,
        default=None,
        metavar="N",
        help=f"random meshes with --library (default {DEFAULT_N_RANDOM})",
    )
    h.add_argument("--contact", default=None, help="contact model name (default: the default)")
    h.add_argument("--json", type=Path, help="also write the report to this JSON file")
    return p


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    parser = _parser()
    args = parser.parse_args(argv)
    if args.command == "hold":
        if args.library == bool(args.objects):
            parser.error("hold: give OBJECT names or --library (one of the two)")
        if args.random is not None and not args.library:
            parser.error("hold: --random goes with --library")
        return _hold(args)
    return _verify(args)


def _write_json(path: Path, data: dict) -> bool:
    """Write ``data`` to ``path`` (its folder created); False with a message on failure."""
    from hoi_envs.util.io import write_json

    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_json(path, data)
    except OSError as e:
        print(f"error: --json {path}: {e}", file=sys.stderr)
        return False
    return True


def _load_object(spec: str) -> ObjectAsset | None:
    """The object ``spec`` names, or None after a message naming it."""
    from smplx_assets.objects.library import load_object
    from smplx_assets.objects.mesh import ObjectError

    try:
        return load_object(spec)
    except ObjectError as e:
        print(f"error: object {spec!r}: {e}", file=sys.stderr)
        return None


def _hold(args: argparse.Namespace) -> int:
    import json

    from hoi_envs.grasp.hold_library import hold_objects, hold_report, library_objects
    from smplx_assets.contact import ContactModelError, contact_model

    try:
        contact = contact_model(args.contact)
    except ContactModelError as e:
        print(f"error: --contact: {e}", file=sys.stderr)
        return 2
    if args.library:
        n_random = DEFAULT_N_RANDOM if args.random is None else args.random
        try:
            objects: list = library_objects(n_random)
        except ValueError as e:
            print(f"error: --random: {e}", file=sys.stderr)
            return 2
    else:
        objects = [_load_object(spec) for spec in args.objects]
        if None in objects:
            return 2
    results = hold_objects(objects, contact)
    report = hold_report(results, contact)
    print(format_hold_table(results))
    print(json.dumps({k: v for k, v in report.items() if k not in ("rows", "objects")}, indent=2))
    if args.json is not None and not _write_json(args.json, report):
        return 2
    return 0


def _verify(args: argparse.Namespace) -> int:
    from hoi_envs.grasp.cache import load_grasps
    from hoi_envs.grasp.reference import load_references
    from hoi_envs.grasp.verify import verify_references

    obj = _load_object(args.object)
    if obj is None:
        return 2
    if args.references is not None:
        try:
            refs = load_references(args.references)
            checks = verify_references(obj, refs)
        except (OSError, ValueError) as e:
            print(f"error: --references {args.references}: {e}", file=sys.stderr)
            return 2
    else:
        checks = verify_references(obj, load_grasps(obj))
    print(format_table(checks))
    data = {"object": obj.name, "checks": [c.to_dict() for c in checks]}
    if args.json is not None and not _write_json(args.json, data):
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
