"""What every command line of the toolkit shares: :mod:`smplx_assets.common.cli`.

The one implementation sits in the bottom layer (``python -m smplx_assets`` uses it); the
environments' and agents' command lines import it under this name.
"""

from smplx_assets.common.cli import HelpFormatter, add_command, make_parser

__all__ = ["HelpFormatter", "add_command", "make_parser"]
