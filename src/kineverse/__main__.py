"""``python -m kineverse``: the ``kineverse`` command."""

import sys

from .cli import main

if __name__ == "__main__":  # importing the module (e.g. API docs tools) runs nothing
    sys.exit(main())
