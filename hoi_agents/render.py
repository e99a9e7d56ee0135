"""``python -m hoi_agents.render``: entry point of :mod:`hoi_agents.cli.render`."""

import sys

from hoi_agents.cli.render import main

if __name__ == "__main__":
    sys.exit(main())
