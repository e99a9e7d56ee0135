"""``python -m hoi_agents.plots``: entry point of :mod:`hoi_agents.cli.plots`."""

import sys

from hoi_agents.cli.plots import main

if __name__ == "__main__":
    sys.exit(main())
