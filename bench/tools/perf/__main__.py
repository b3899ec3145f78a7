"""``python -m bench.tools.perf``: the benchmarks (as ``run-bench perf``)."""

import sys

from bench.tools.perf import main

sys.exit(main())
