"""Command line of the grasp references.

Usage::

    python -m hoi_envs.grasp verify OBJECT [--references FILE.npz] [--json OUT.json]

``OBJECT`` is a library name or a mesh file (as ``load_object`` takes it). ``verify`` runs
both checks of :mod:`hoi_envs.grasp.verify` (the reference replayed on the free object, and
the hand closing on it from the grip's pre-shape, each followed by a 10 cm lift from the
table) on the object's synthesised references (cached; synthesised on first use) or on
``--references`` (an ``.npz`` of :func:`~hoi_envs.grasp.reference.save_references`, e.g.
imported GRAB references), prints one row per reference and, with ``--json``, writes them.
Exit status 2 on a bad object, reference file or output path, with a message naming it
(the output's folder is created).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hoi_envs.grasp.verify import ReferenceCheck
from hoi_envs.util.cli import add_command, make_parser

__all__ = ["format_table", "main"]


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


def _parser() -> argparse.ArgumentParser:
    p = make_parser("python -m hoi_envs.grasp", __doc__)
    sub = p.add_subparsers(dest="command", required=True)
    v = add_command(sub, "verify", "check that references lift the free object")
    v.add_argument("object", help="library object name or mesh file")
    v.add_argument("--references", type=Path, help=".npz of references (default: synthesised)")
    v.add_argument("--json", type=Path, help="also write the checks to this JSON file")
    return p


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    args = _parser().parse_args(argv)
    from hoi_envs.grasp.cache import load_grasps
    from hoi_envs.grasp.reference import load_references
    from hoi_envs.grasp.verify import verify_references
    from hoi_envs.util.io import write_json
    from smplx_assets.objects.library import load_object
    from smplx_assets.objects.mesh import ObjectError

    try:
        obj = load_object(args.object)
    except ObjectError as e:
        print(f"error: object {args.object!r}: {e}", file=sys.stderr)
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
    if args.json is not None:
        try:
            args.json.parent.mkdir(parents=True, exist_ok=True)
            write_json(args.json, {"object": obj.name, "checks": [c.to_dict() for c in checks]})
        except OSError as e:
            print(f"error: --json {args.json}: {e}", file=sys.stderr)
            return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
