"""The lab's targets, measured in a real browser: ``python tools/lab_latency.py [SCENE] [--changes N]``.

Starts ``run-bench lab SCENE --no-browser`` (the scene's own resolution: spot-square is 256^2), opens it in
headless Chromium (selenium, as the tests do) and measures, with the page's own clock (performance.now):

* change -> GL's image on screen: from the number input's change event to the canvas drawn with the reply
  (the page records it as ``document.body.dataset.lastChangeMs``), per change;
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
import threading
import time
from pathlib import Path

ROOT = Path(__file__).parent.parent
sys.path.insert(0, str(ROOT / "tests"))
KEY = "lights[0].quadratic_attenuation"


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
    from chromium import chromium

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scene", nargs="?", default=str(ROOT / "scenes" / "spot-square.toml"))
    parser.add_argument("--changes", type=int, default=1000)
    parser.add_argument("--out", default="/tmp/lab-latency-reports")
    args = parser.parse_args()
    command = [sys.executable, "-m", "bench.cli", "lab", args.scene, "--no-browser", "--out", args.out]
    process = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE, text=True)
    url = process.stdout.readline().strip()
    threading.Thread(target=process.stdout.read, daemon=True).start()
    try:
        with chromium() as browser:
            return measure(browser, url, process.pid, args.changes)
    finally:
        process.terminate()
        process.wait(20)


def wait_for(driver, script: str, seconds: float = 120, *args):
    deadline = time.monotonic() + seconds
    while not (value := driver.execute_script(script, *args)):
        if time.monotonic() > deadline:
            raise TimeoutError(script)
        time.sleep(0.005)
    return value


CHANGE = """
const [key, value, done] = [arguments[0], arguments[1], arguments[arguments.length - 1]];
const field = document.querySelector(`input.value[data-key="${key}"]`);
const gl = document.getElementById('gl-image'), phys = document.getElementById('physical-image');
const generation = Number(gl.dataset.generation) + 1;
const start = performance.now();
field.value = String(value);
field.dispatchEvent(new Event('change'));
const poll = () => {
  if (Number(gl.dataset.generation) >= generation) done([performance.now() - start, generation]);
  else setTimeout(poll, 1);
};
poll();
"""
FIRST_PHYSICAL = """
const [generation, start, done] = [arguments[0], arguments[1], arguments[arguments.length - 1]];
const phys = document.getElementById('physical-image');
const poll = () => {
  if (Number(phys.dataset.generation) === generation) done(performance.now() - start);
  else setTimeout(poll, 2);
};
poll();
"""


def measure(browser, url: str, pid: int, changes: int) -> int:
    browser.set_script_timeout(120)
    browser.get(url)
    wait_for(browser, "return document.body.dataset.ready === '1'")
    wait_for(browser, "return Number(document.getElementById('physical-spp').textContent) > 0")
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
