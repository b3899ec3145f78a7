"""``python -m bench.perf``: the benchmarks (as ``run-bench perf``)."""

import sys

from bench.perf import main

sys.exit(main())
