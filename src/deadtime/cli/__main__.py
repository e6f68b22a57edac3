"""``python -m deadtime.cli``."""

import sys

from deadtime.cli import main

sys.exit(main())
