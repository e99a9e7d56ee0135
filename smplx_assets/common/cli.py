"""What every command line of the toolkit shares: one help formatter, one parser factory.

The module docstrings that serve as ``--help`` descriptions are reStructuredText with
``Usage::`` blocks; :class:`HelpFormatter` prints them as written (argparse's default
reflows them into one paragraph) and appends each argument's default to its help.
"""

from __future__ import annotations

import argparse


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Keeps the description's line breaks; adds ``(default: X)`` where a default says more.

    A default is shown unless it is ``None``/``False`` (an unset option or a flag), or the
    help already mentions a default.
    """

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (
            default is None
            or default is False
            or default is argparse.SUPPRESS
            or "default" in text
            or not action.option_strings
        ):
            return text
        shown = " ".join(map(str, default)) if isinstance(default, (list, tuple)) else default
        return f"{text} (default: {str(shown).replace('%', '%%')})"


def make_parser(prog: str, description: str | None) -> argparse.ArgumentParser:
    """An ``ArgumentParser`` with the shared formatter and ``prog`` as the user types it.

    Args:
        prog: The command, e.g. ``"python -m hoi_agents.train"``.
        description: Usually the module docstring.
    """
    return argparse.ArgumentParser(
        prog=prog, description=description, formatter_class=HelpFormatter
    )


def add_command(
    subparsers: argparse._SubParsersAction, name: str, help: str
) -> argparse.ArgumentParser:
    """A sub-command parser with the shared formatter; ``help`` is also its description."""
    return subparsers.add_parser(name, help=help, description=help, formatter_class=HelpFormatter)
