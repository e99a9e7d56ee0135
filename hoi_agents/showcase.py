"""``python -m hoi_agents.showcase``: entry point of :mod:`hoi_agents.cli.showcase`."""

import sys

from hoi_agents.cli.showcase import main

if __name__ == "__main__":
    sys.exit(main())
