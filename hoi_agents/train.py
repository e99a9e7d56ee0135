"""``python -m hoi_agents.train``: entry point of :mod:`hoi_agents.cli.train`."""

import sys

from hoi_agents.cli.train import main

if __name__ == "__main__":
    sys.exit(main())
