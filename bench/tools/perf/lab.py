"""The lab's latency in a real browser: a changed value until GL's image is on screen, from a warm page.

``measure_lab`` starts ``run-bench lab SCENE --no-browser`` as a user does
(a new process, ``cfg.lab_scene`` at its own resolution), opens its page in
headless Chromium (Selenium: ``bench.tools.perf.browser``) and waits until the
page is ready and the path tracer has shown its first image.  Then, per
change (``cfg.lab_changes`` of them), it types a new value of the first
light's quadratic attenuation into its number input and times, on the page's
own clock (``performance.now``), from the input's change event to the canvas
drawn with that change's GL image (the image's ``data-generation``); each next
change waits for the previous one's first physical image, so that every
change finds the path tracer running, as a user's does.  The figure is the
median; without Chromium, chromedriver or Selenium there is none, and the
report says why.

``tools/lab_latency.py`` measures more of the lab with the same scripts
(many changes in a row, the physical side's first image and its error target,
the server's memory).
"""

from __future__ import annotations

import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from bench.tools.perf import browser
from bench.tools.perf.config import Config
from bench.tools.perf.renders import Progress, scene_files

KEY = "lights[0].quadratic_attenuation"  # every lab scene's first light is positional or a spot
PAGE_TIMEOUT_S = 120

# Types ``value`` into the number input of ``key`` and answers [ms until GL's image of it is drawn, its generation].
CHANGE = """
const [key, value, done] = [arguments[0], arguments[1], arguments[arguments.length - 1]];
const field = document.querySelector(`input.value[data-key="${key}"]`);
const gl = document.getElementById('gl-image');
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
# Answers the ms from ``start`` (performance.now) until the physical image of ``generation`` is drawn.
FIRST_PHYSICAL = """
const [generation, start, done] = [arguments[0], arguments[1], arguments[arguments.length - 1]];
const phys = document.getElementById('physical-image');
const poll = () => {
  if (Number(phys.dataset.generation) === generation) done(performance.now() - start);
  else setTimeout(poll, 2);
};
poll();
"""
READY = "return document.body.dataset.ready === '1' && Number(document.getElementById('physical-spp').textContent) > 0"


def wait_for(driver: Any, script: str, seconds: float = PAGE_TIMEOUT_S, *args: Any) -> Any:
    """Poll ``script`` in the page until it returns something true; TimeoutError after ``seconds``."""
    deadline = time.monotonic() + seconds
    while not (value := driver.execute_script(script, *args)):
        if time.monotonic() > deadline:
            raise TimeoutError(f"the lab's page: no answer within {seconds:g} s to {script!r}")
        time.sleep(0.005)
    return value


@contextmanager
def lab_page(scene: Path, out: Path) -> Iterator[tuple[Any, int]]:
    """(driver, server pid): ``run-bench lab scene --no-browser --out out`` running and its page open and warm
    in headless Chromium; both stopped after the block."""
    command = [sys.executable, "-m", "bench.cli", "lab", str(scene), "--no-browser", "--out", str(out)]
    server = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    profile = tempfile.mkdtemp(prefix="perf-lab-chromium-")
    driver = None
    try:
        url = server.stdout.readline().strip()  # the lab prints its address first
        if not url.startswith("http://127.0.0.1:"):
            raise RuntimeError(f"run-bench lab did not start (exit status {server.poll()}): {url!r}")
        threading.Thread(target=server.stdout.read, daemon=True).start()  # the rest, so that it never blocks
        driver = browser.start(profile, ("--disable-gpu", "--window-size=1400,1000"))
        driver.set_script_timeout(PAGE_TIMEOUT_S)
        driver.get(url)
        wait_for(driver, READY)
        yield driver, server.pid
    finally:
        if driver is not None:
            driver.quit()
        server.terminate()
        server.wait(20)
        shutil.rmtree(profile, ignore_errors=True)


def unavailable() -> str | None:
    """Why the lab's page cannot be measured here (no Chromium, chromedriver or Selenium), or None."""
    if missing := browser.missing():
        return f"{', '.join(missing)} not found (make setup installs chromium and chromium-driver)"
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "Selenium is not installed (pip install -e '.[test]')"
    return None


def measure_lab(cfg: Config, progress: Progress) -> dict[str, Any]:
    """The lab's latency of the module docstring: per change the ms until GL's image is on screen, and their
    median; ``{"measured": False, "reason": ...}`` where no browser can run."""
    path = scene_files((cfg.lab_scene,))[0]
    result: dict[str, Any] = {"scene": path.stem, "changes": cfg.lab_changes, "key": KEY}
    if reason := unavailable():
        return {**result, "measured": False, "reason": reason}
    progress(f"the lab: {path.stem} in headless Chromium, {cfg.lab_changes} changes")
    gl_ms, physical_ms = [], []
    with tempfile.TemporaryDirectory(prefix="perf-lab-") as tmp, lab_page(path, Path(tmp)) as (driver, _):
        width = driver.execute_script("return document.getElementById('gl-image').width")
        for i in range(cfg.lab_changes):
            start = driver.execute_script("return performance.now()")
            ms, generation = driver.execute_async_script(CHANGE, KEY, 0.2 + 0.05 * (i % 10))
            gl_ms.append(float(ms))
            physical_ms.append(float(driver.execute_async_script(FIRST_PHYSICAL, generation, start)))
    return {**result, "measured": True, "width": width, "gl_on_screen_ms": gl_ms, "physical_first_ms": physical_ms,
            "median_ms": statistics.median(gl_ms), "max_ms": max(gl_ms)}  # fmt: skip
