"""``python -m dqmr``: the ``dqmr`` command."""

import sys

from .cli import main

sys.exit(main())
