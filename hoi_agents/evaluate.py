"""``python -m hoi_agents.evaluate``: entry point of :mod:`hoi_agents.cli.evaluate`."""

import sys

from hoi_agents.cli.evaluate import main

if __name__ == "__main__":
    sys.exit(main())
