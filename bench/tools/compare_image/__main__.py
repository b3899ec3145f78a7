"""``python -m bench.tools.compare_image``: the same as ``run-bench compare-image``."""

import sys

from bench.tools.compare_image import main

sys.exit(main())
