"""`python -m lenticad`: the same command as `lenticad`."""

import sys

from .cli import main

sys.exit(main())
