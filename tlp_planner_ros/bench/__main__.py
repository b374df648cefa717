"""Entry point of ``python -m tlp_planner_ros.bench`` (the ``tlp_bench`` command)."""

import sys

from .cli import main

sys.exit(main())
