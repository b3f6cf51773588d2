"""``python -m evade.cli``."""

import sys

from .main import main

sys.exit(main())
