"""``python -m bench.compare_image``: the same as ``run-bench compare-image``."""

import sys

from bench.compare_image import main

sys.exit(main())
