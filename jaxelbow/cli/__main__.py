"""``python -m jaxelbow.cli``: the same as the ``jaxelbow`` console script."""

import sys

from . import main

sys.exit(main())
