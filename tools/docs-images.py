"""Render the manual's pictures of a report (docs/images/*.png) from a real run, in headless Chromium.

    .venv/bin/python tools/docs-images.py                      # runs `run-bench teapot-gold point-sphere` first
    .venv/bin/python tools/docs-images.py --report reports     # the pages of an existing run (make bench)
    make docs-images

The pages are the report's own, opened as a person opens them (file:// in Chromium through Selenium and
chromedriver, started as the browser tests start it: tests/browser.py) once their images are decoded;
the pictures are screenshots of parts of them, taken by the browser at a reduced scale to stay small:

- report-total.png: a scene page's total: GL beside the path-traced render, the A/B viewer, the signed
  and absolute error maps and the FLIP map with their colour bars;
- report-ladder.png: the scene's error ladder, the waterfall from GL as configured to physical light;
- report-index.png: the index page's table of scenes;
- lab.png: the window of `run-bench lab spot-square` once its path tracer has reached the 2 % target;
- laws-distance.svg, laws-cones.svg: the two charts of `run-bench laws --range 8`, as its page draws them.

Nothing is drawn by hand. Rerun it when the report's pages change.
"""

from __future__ import annotations

import argparse
import base64
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
IMAGES = ROOT / "docs" / "images"
RUN_BENCH = Path(sys.executable).parent / "run-bench"
SCALE = 0.75  # of a CSS pixel: the pictures stay a few hundred kB


def open_page(driver, page: Path) -> None:
    """Load ``page`` and wait until the report's script says its images are decoded (body[data-ready])."""
    driver.get(page.as_uri())
    deadline = time.monotonic() + 60
    script = ("return document.readyState === 'complete'"
              " && (!document.querySelector('canvas') || !!document.body.dataset.ready)")  # fmt: skip
    while not driver.execute_script(script):
        if time.monotonic() > deadline:
            raise RuntimeError(f"{page}: the page did not finish loading")
        time.sleep(0.1)
    if driver.execute_script("return document.body.dataset.ready || 'none'") not in ("1", "none"):
        raise RuntimeError(f"{page}: the page's script reported an error")


def screenshot(driver, selector: str, path: Path, max_height: float = 1e9) -> None:
    """A PNG of the elements ``selector`` matches, cut to the box around them and their content, at most
    ``max_height`` CSS pixels tall, at ``SCALE``, written to ``path``. The page's sticky toolbar is taken
    out of the way first."""
    box = driver.execute_script(
        "const bar = document.getElementById('toolbar'); if (bar) bar.style.position = 'static';"
        "const found = [...document.querySelectorAll(arguments[0])]; found[0].scrollIntoView();"
        "const rects = found.flatMap(e => [e, ...e.querySelectorAll('*')]).map(e => e.getBoundingClientRect())"
        "  .filter(r => r.width > 0 && r.height > 0);"
        "const left = Math.min(...rects.map(r => r.left)), top = Math.min(...rects.map(r => r.top));"
        "const right = Math.max(...rects.map(r => r.right)), bottom = Math.max(...rects.map(r => r.bottom));"
        "return [left + window.scrollX - 8, top + window.scrollY - 8, right - left + 16,"
        "        Math.min(bottom - top + 16, arguments[1])];",
        selector,
        max_height,
    )
    capture(driver, box, path)


def capture(driver, box: list[float], path: Path) -> None:
    """The page's pixels in ``box`` (x, y, width, height in CSS pixels of the document), at ``SCALE``, as a PNG."""
    clip = dict(zip(("x", "y", "width", "height"), box, strict=True), scale=SCALE)
    shot = driver.execute_cdp_cmd(
        "Page.captureScreenshot", {"format": "png", "clip": clip, "captureBeyondViewport": True}
    )
    path.write_bytes(base64.b64decode(shot["data"]))
    print(f"docs-images: wrote {path.relative_to(ROOT)} ({path.stat().st_size // 1024} kB)", file=sys.stderr)


def lab_screenshot(driver, scene: str, work: Path) -> None:
    """``run-bench lab SCENE --no-browser`` opened at the address it prints, shown once the physical side is done."""
    command = [str(RUN_BENCH), "lab", scene, "--no-browser", "--out", str(work / "lab")]
    lab = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        driver.get(lab.stdout.readline().strip())
        done = ("const t = document.getElementById('physical-error').textContent;"
                "return document.body.dataset.ready === '1' && t.endsWith('%') && parseFloat(t) <= 2.0")  # fmt: skip
        deadline = time.monotonic() + 600
        while not driver.execute_script(done):
            if time.monotonic() > deadline:
                raise RuntimeError("run-bench lab: the physical side did not reach 2 % in 10 minutes")
            time.sleep(0.5)
        time.sleep(1)  # the figures of the last batch follow its image
        window = driver.execute_script("return [window.scrollX, window.scrollY, innerWidth, innerHeight]")
        capture(driver, window, IMAGES / "lab.png")  # the window, as a person sees it
    finally:
        lab.terminate()
        lab.wait(30)


def laws_pictures(work: Path) -> None:
    """The atlas's two charts, cut out of the page of ``run-bench laws --range 8`` (standalone SVG)."""
    subprocess.run([str(RUN_BENCH), "laws", "--range", "8", "--out", str(work / "laws"), "--quiet"], cwd=ROOT,
                   check=True)  # fmt: skip
    page = (work / "laws" / "index.html").read_text(encoding="utf-8")
    charts = re.findall(r"<svg\b.*?</svg>", page, flags=re.S)
    for name, chart in zip(("laws-distance.svg", "laws-cones.svg"), charts, strict=True):
        (IMAGES / name).write_text(chart + "\n", encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--report", type=Path, help="a run-bench output folder (default: run one)")
    parser.add_argument("--no-lab", action="store_true", help="leave out the lab's picture")
    parser.add_argument(
        "--scenes",
        default="teapot-gold,point-sphere",
        help="scenes to run (default teapot-gold,point-sphere); the first one's page is shown",
    )
    args = parser.parse_args(argv)
    sys.path.insert(0, str(ROOT / "tests"))
    import browser  # the browser tests' start of Chromium

    if browser.missing():
        print(f"docs-images: {', '.join(browser.missing())} not found: run `make setup`", file=sys.stderr)
        return 2
    work = Path(tempfile.mkdtemp(prefix="docs-images-"))
    try:
        report = args.report
        if report is None:
            report = work / "report"
            run = [str(RUN_BENCH), *args.scenes.split(","), "--out", str(report), "--quiet"]
            subprocess.run(run, cwd=ROOT, check=True)
        driver = browser.start(str(work / "profile"), ("--disable-gpu", "--window-size=1400,1000",
                                                       "--force-device-scale-factor=1"))  # fmt: skip
        try:
            IMAGES.mkdir(parents=True, exist_ok=True)
            laws_pictures(work)
            open_page(driver, report / args.scenes.split(",")[0] / "index.html")
            screenshot(driver, "#term-total .panel", IMAGES / "report-total.png")
            screenshot(driver, "#ladder svg", IMAGES / "report-ladder.png")
            open_page(driver, report / "index.html")
            screenshot(driver, "#scenes", IMAGES / "report-index.png", max_height=720)
            if not args.no_lab:
                lab_screenshot(driver, "spot-square", work)
        finally:
            driver.quit()
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
