"""``python -m benchmarks``: see `benchmarks.main`."""

import sys

from . import main

sys.exit(main())
