"""python -m railcart.bench: the same as railcart bench (also runs its child measurements)."""

import sys

from .cli import main

sys.exit(main())
