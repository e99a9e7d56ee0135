"""``python -m hoi_agents.ablate``: entry point of :mod:`hoi_agents.cli.ablate`."""

import sys

from hoi_agents.cli.ablate import main

if __name__ == "__main__":
    sys.exit(main())
