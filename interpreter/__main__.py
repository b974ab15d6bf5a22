"""``python -m armscript.interpreter`` is the ``arm`` command."""

import sys

from .cli import main

sys.exit(main())
