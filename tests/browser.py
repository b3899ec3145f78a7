"""Headless Chromium driven by Selenium, as the browser tests start it: ``bench.tools.perf.browser``, which
``run-bench perf`` starts the lab's page in too."""

from bench.tools.perf.browser import CHROMEDRIVER, CHROMIUM, FLAGS, missing, start

__all__ = ["CHROMEDRIVER", "CHROMIUM", "FLAGS", "missing", "start"]
