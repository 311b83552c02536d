"""``python -m lenticad.cli``."""

import sys

from . import main

sys.exit(main())
