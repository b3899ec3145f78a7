"""More of the lab, measured in a real browser: ``python tools/lab_latency.py [SCENE] [--changes N]``.

``run-bench perf`` measures the lab's latency (``bench.tools.perf.lab``: a change until GL's image is on
screen, from a warm page).  This script starts the lab the same way (``lab_page``: ``run-bench lab SCENE
--no-browser``, the scene's own resolution: spot-square is 256^2, headless Chromium) and measures, with the
page's own clock (performance.now) and the same scripts:

* change -> GL's image on screen, per change, each change after the path tracer settled;
* N changes in a row (a slider dragged back and forth) -> GL's image on screen;
* change -> the first physical image of that change on screen;
* the time from a change until the physical side's median relative error reaches 2 % (the default run's);
* the server's resident memory (its process and the path tracer's) before and after N changes.

Prints the medians; a benchmark, not a test (nothing here passes or fails).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

from bench.tools.perf.lab import CHANGE, FIRST_PHYSICAL, KEY, lab_page, unavailable, wait_for

ROOT = Path(__file__).parent.parent


def rss_mib(pid: int) -> float:
    """Resident memory of ``pid`` and its children, MiB (from /proc)."""
    pids = [pid, *map(int, subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout.split())]
    total = 0
    for p in pids:
        for line in Path(f"/proc/{p}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                total += int(line.split()[1])
    return total / 1024


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scene", nargs="?", default=str(ROOT / "scenes" / "spot-square.toml"))
    parser.add_argument("--changes", type=int, default=1000)
    parser.add_argument("--out", default="/tmp/lab-latency-reports")
    args = parser.parse_args()
    if reason := unavailable():
        print(f"lab_latency: {reason}", file=sys.stderr)
        return 2
    with lab_page(Path(args.scene), Path(args.out)) as (browser, pid):
        return measure(browser, pid, args.changes)


def measure(browser, pid: int, changes: int) -> int:
    gl_ms, first_ms, target_s = [], [], []
    for i in range(7):  # each change waits for its physical side: the first image and the 2 % target
        start = browser.execute_script("return performance.now()")
        ms, generation = browser.execute_async_script(CHANGE, KEY, 0.2 + 0.05 * i)
        gl_ms.append(ms)
        first_ms.append(browser.execute_async_script(FIRST_PHYSICAL, generation, start))
        t0 = time.perf_counter()
        wait_for(browser, "const t = document.getElementById('physical-error').textContent;"
                          "return t.endsWith('%') && parseFloat(t) <= 2.0", 300)  # fmt: skip
        target_s.append(time.perf_counter() - t0 + first_ms[-1] / 1000)
    before = rss_mib(pid)
    burst = []
    for i in range(changes):  # one after the other, as a slider dragged back and forth
        burst.append(browser.execute_async_script(CHANGE, KEY, 0.2 + 0.3 * abs(((i % 20) - 10) / 10))[0])
    time.sleep(2)
    after = rss_mib(pid)
    width = browser.execute_script("return document.getElementById('gl-image').width")
    print(f"image {width}x{width}; medians over {len(gl_ms)} changes with the path tracer settled, then {changes}:")
    print(f"  change -> GL image on screen: {statistics.median(gl_ms):.1f} ms (max {max(gl_ms):.1f})")
    print(f"  change -> GL image, {changes} changes in a row: {statistics.median(burst):.1f} ms "
          f"(95th percentile {sorted(burst)[int(0.95 * len(burst))]:.1f})")  # fmt: skip
    print(f"  change -> first physical image on screen: {statistics.median(first_ms):.0f} ms")
    print(f"  change -> 2 % median relative error: {statistics.median(target_s):.2f} s")
    print(f"  server memory (both processes): {before:.0f} MiB before, {after:.0f} MiB after {changes} changes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
