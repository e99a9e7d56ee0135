"""``python -m hoi_agents.distill``: entry point of :mod:`hoi_agents.cli.distill`."""

import sys

from hoi_agents.cli.distill import main

if __name__ == "__main__":
    sys.exit(main())
