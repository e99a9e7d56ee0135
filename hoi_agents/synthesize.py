"""``python -m hoi_agents.synthesize``: entry point of :mod:`hoi_agents.cli.synthesize`."""

import sys

from hoi_agents.cli.synthesize import main

if __name__ == "__main__":
    sys.exit(main())
