"""``python -m orienttrack``: the ``orienttrack`` command (see :mod:`orienttrack.cli`)."""

import sys

from .cli import main

sys.exit(main())
