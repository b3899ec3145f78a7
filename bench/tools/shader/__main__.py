"""``python -m bench.tools.shader``: the same as ``run-bench shader``."""

import sys

from bench.tools.shader import main

sys.exit(main())
