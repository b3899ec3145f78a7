"""The self-contained HTML report: an index page with a card per scene, and one page per scene.

``write_report(results, images, out_dir, perf)`` turns a run's results (``bench.results.Results``,
schema "bench-results/3") and its images into::

    out_dir/index.html           a card per scene, the software versions, the optional performance section
    out_dir/<stem>/index.html    per scene: the renders, error maps, metrics, falloff, ladder, parameters

The pages need no network. A scene page embeds its renders as float32 arrays (zlib-compressed,
base64) that the page's inline script (``templates/viewer.js``) draws to canvases, with an
exposure control, an sRGB toggle, an A/B flip, a wipe slider and the exact pixel values on hover;
images that need none of that are PNG data URIs in plain ``<img>`` elements (thumbnails, error
maps, colour bars). Charts are inline SVG (``charts``). All HTML comes from Jinja templates in
``templates/`` with autoescaping on; data for the inline script is JSON with ``<``, ``>`` and
``&`` escaped, so no scene text can close a tag.

The results are typed: a document missing a field is refused (``bench.results.ResultsError``,
naming the field) before anything is written. Numbers that do not exist (null, NaN) show as
"n/a", and so do images a scene lacks.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any
from urllib.parse import quote

import numpy as np

from bench.base.files import write_text
from bench.report import kit
from bench.report.format import slug
from bench.report.views import card, perf_view, scene_page, software_view
from bench.results.document import Results, parse_results


def write_report(
    results: Results | Mapping[str, Any],
    images: Mapping[str, Mapping[str, np.ndarray]],
    out_dir: Path,
    perf: dict[str, Any] | None = None,
    earlier: Sequence[tuple[str, str]] = (),
) -> Path:
    """Write ``out_dir/index.html`` and ``out_dir/<stem>/index.html`` per scene; return the index path.

    ``results`` is a ``Results`` or its plain form (a parsed results.json), ``images[stem]`` maps names
    such as "gl.total", "phys.total", "phys.total.stderr", "signed.total" and "flip.total" to
    float arrays, ``perf`` is the optional parsed perf.json and ``earlier`` the (folder, date) of scene
    folders of earlier runs in ``out_dir`` that the index lists apart. Scene pages are written first and
    the index last, each through a temporary file, so no page is ever half-written.
    """
    results = parse_results(results)
    out_dir = Path(out_dir)
    env = kit.environment()
    taken = {"index.html"}  # no scene folder may take the index's name
    cards = []
    for scene in results.scenes:
        folder = slug(scene.stem, taken)
        imgs = images.get(scene.stem, {})
        page = scene_page(scene, results, imgs)
        write_text(out_dir / folder / "index.html", env.get_template("scene.html.j2").render(page=page))
        cards.append(card(scene, folder, imgs))
    index = {
        "cards": cards,
        "perf": perf_view(perf, out_dir) if perf is not None else None,
        "earlier": [{"href": f"{quote(name)}/index.html", "name": name, "date": date} for name, date in earlier],
        **software_view(results),
    }
    path = out_dir / "index.html"
    write_text(path, env.get_template("index.html.j2").render(page=index))
    return path
