"""python -m railcart: the same as the railcart command."""

import sys

from railcart.cli import main

sys.exit(main())
