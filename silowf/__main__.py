"""``python -m silowf`` = the ``silowf`` command."""

import sys

from .cli import main

sys.exit(main())
