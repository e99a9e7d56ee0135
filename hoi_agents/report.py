"""``python -m hoi_agents.report``: entry point of :mod:`hoi_agents.cli.report`."""

import sys

from hoi_agents.cli.report import main

if __name__ == "__main__":
    sys.exit(main())
