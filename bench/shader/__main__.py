"""``python -m bench.shader``: the same as ``run-bench shader``."""

import sys

from bench.shader import main

sys.exit(main())
