"""``python -m kineverse``: the ``kineverse`` command."""

import sys

from .cli import main

sys.exit(main())
