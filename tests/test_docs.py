"""The manual: the site builds in strict mode, every subcommand has its page, the tables and pictures come from runs.

The site is MkDocs (mkdocs.yml, docs/); `make docs` builds it as the first test does. Strict mode turns
every warning into a failure: a link to a missing page or anchor, a page left out of the navigation,
a missing table (pymdownx.snippets' check_paths) and an API name mkdocstrings cannot resolve.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).parent.parent
DOCS = ROOT / "docs"
MKDOCS = Path(sys.executable).parent / "mkdocs"
ENV = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}  # Material's notice about its successor, not a warning of ours


def build(config: Path, site: Path) -> subprocess.CompletedProcess:
    return subprocess.run([str(MKDOCS), "build", "--strict", "--config-file", str(config), "--site-dir", str(site)],
                          cwd=ROOT, capture_output=True, text=True, env=ENV)  # fmt: skip


def nav_pages(nav: list) -> list[str]:
    """Every page file the navigation names."""
    pages = []
    for entry in nav:
        for value in entry.values() if isinstance(entry, dict) else [entry]:
            pages += nav_pages(value) if isinstance(value, list) else [value]
    return pages


def config() -> dict:
    return yaml.safe_load((ROOT / "mkdocs.yml").read_text())


def test_the_site_builds_in_strict_mode(tmp_path):
    proc = build(ROOT / "mkdocs.yml", tmp_path / "site")
    assert proc.returncode == 0, proc.stderr
    for page in nav_pages(config()["nav"]):
        assert (tmp_path / "site" / page.replace(".md", ".html")).is_file(), page
    # The API reference is generated from the docstrings: the functions the README's Python example calls.
    for page, names in {"scene": ["load_scene", "with_overrides"], "gl": ["shade_image", "light_vertices"],
                        "physical": ["render_terms"], "compare": ["compare_terms"]}.items():  # fmt: skip
        html = (tmp_path / "site" / "api" / f"{page}.html").read_text()
        for name in names:
            assert f'id="bench.{page}.{name}"' in html, (page, name)
    assert "Read and validate a TOML scene file." in (tmp_path / "site" / "api" / "scene.html").read_text()


def test_the_strict_build_fails_on_a_broken_link_a_missing_anchor_and_a_page_left_out(tmp_path):
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "index.md").write_text("# Home\n\n[gone](missing.md), [no such part](other.md#nowhere)\n")
    (docs / "other.md").write_text("# Other\n")
    (docs / "stray.md").write_text("# Not in the navigation\n")
    settings = config()
    settings.update(docs_dir=str(docs), nav=[{"Home": "index.md"}, {"Other": "other.md"}], exclude_docs="")
    settings["plugins"] = ["search"]  # the API reference is not what this test is about
    (tmp_path / "mkdocs.yml").write_text(yaml.safe_dump(settings))
    proc = build(tmp_path / "mkdocs.yml", tmp_path / "site")
    assert proc.returncode != 0
    assert "missing.md" in proc.stderr and "#nowhere" in proc.stderr and "stray.md" in proc.stderr, proc.stderr


def test_every_subcommand_in_the_help_has_its_page():
    from bench.cli import SUBCOMMANDS, build_parser

    listed = re.findall(r"^  run-bench (\S+)", build_parser().format_help(), re.M)
    assert listed == list(SUBCOMMANDS)
    pages = nav_pages(config()["nav"])
    for name in listed:
        page = DOCS / f"{name}.md"
        assert page.is_file() and f"{name}.md" in pages, name
        assert page.read_text().startswith(f"# `run-bench {name}`"), name


def test_every_measured_table_comes_from_a_run_and_is_included():
    included = {m for page in DOCS.glob("*.md") for m in re.findall(r'^--8<-- "([^"]+)"$', page.read_text(), re.M)}
    written = {p.name for p in (DOCS / "tables").glob("*.md")}
    assert included == written
    stamp = re.compile(r"^\*Measured \d{4}-\d{2}-\d{2} by `tools/docs-tables\.py (\w+)` on .+ cores.+\*$")
    for name in written:
        first = (DOCS / "tables" / name).read_text().split("\n", 1)[0]
        match = stamp.match(first)
        assert match and f"{match.group(1)}.md" == name, first


def test_the_pictures_are_committed_small_and_shown():
    pictures = sorted((DOCS / "images").glob("*.png"))
    assert len(pictures) >= 2
    shown = "\n".join(p.read_text() for p in [ROOT / "README.md", *DOCS.glob("*.md")])
    for picture in pictures:
        assert picture.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert picture.stat().st_size < 400_000, picture.name
        assert f"images/{picture.name}" in shown, picture.name


def test_the_readme_is_a_short_tour_that_links_every_subcommands_page():
    from bench.cli import SUBCOMMANDS

    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= 150
    top = "\n".join(lines[:40])
    assert "make bench" in top and "make test" in top
    for name in SUBCOMMANDS:
        rows = [line for line in lines if re.match(rf"\| \[`run-bench {name}[ `]", line)]
        assert any(f"](docs/{name}.md)" in row for row in rows), name
    for target in re.findall(r"\]\(([^)#]+)[^)]*\)", "\n".join(lines)):
        assert target.startswith("http") or (ROOT / target).is_file(), target
    assert len(re.findall(r"!\[[^\]]*\]\(docs/images/[^)]+\.png\)", "\n".join(lines))) >= 2
