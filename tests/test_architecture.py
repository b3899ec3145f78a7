"""The package is shaped like its data flow: each stage imports only the stages before it, and no import cycles.

The stages are bench/'s folders, in the order the data flows (``FOLDERS``); a module may import its own
stage and earlier ones (imports inside functions count too):

    base      bench (the variant), bench.base.*  (files, messages, limits, term names)
    laws      bench.laws.*      the light laws: GL's attenuation and spot, the registry
    scene     bench.scene.*     the scene model, its files and model formats
    model     bench.results.model (the typed results, which the later stages produce)
    sides     bench.gl.* + bench.opengl.* | bench.physical.*  (GL's side, the physical side: neither imports the other)
    compare   bench.compare.*   (no Mitsuba, Dr.Jit only as FLIP's and CIEDE2000's array library)
    analysis  bench.analysis.*  (both sides at once)
    outputs   bench.io.*, bench.results.* (results.json: the model's document and its files)
    report    bench.report.*
    run       bench.run.*       a run computed and written, and what every command's main shares
    tools     bench.tools.*     each tool its own room: none imports another
    entry     bench.cli, bench.pytest_plugin  (the only modules at bench/'s top, with bench itself)

A folder of bench/ that is not in ``FOLDERS`` fails ``test_every_folder_is_a_stage``. A module's private names
(``_name``) are its own package's: no module imports one from another package.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).parent.parent / "bench"
# bench/'s folders in the order the data flows; a stage is one folder, or folders that share a rank.
FOLDERS = [
    ("base", ("base",)),
    ("laws", ("laws",)),
    ("scene", ("scene",)),
    ("model", ("results.model",)),
    ("sides", ("gl", "opengl", "physical")),
    ("compare", ("compare",)),
    ("analysis", ("analysis",)),
    ("outputs", ("io", "results")),
    ("report", ("report",)),
    ("run", ("run",)),
    ("tools", ("tools",)),
]
ENTRY_POINTS = ("bench.cli", "bench.pytest_plugin")  # with bench itself, the only modules at bench/'s top
TOOL_ROOMS = tuple(
    sorted(
        f"bench.tools.{p.stem}"
        for p in (ROOT / "tools").iterdir()
        if p.name != "__init__.py" and (p.suffix == ".py" or (p / "__init__.py").exists())
    )
)
STAGES = [
    ("base", ("bench", "bench.base")),
    *[(name, tuple(f"bench.{f}" for f in folders)) for name, folders in FOLDERS[1:] if name != "tools"],
    ("tools", ("bench.tools", *TOOL_ROOMS)),
    ("entry", ENTRY_POINTS),
]
SIBLINGS = {"bench.gl": ("bench.physical",), "bench.opengl": ("bench.physical",),
            "bench.physical": ("bench.gl", "bench.opengl")}  # fmt: skip
NO_RENDERING = ("bench.compare",)  # may not import these third-party packages:
RENDERERS = ("mitsuba", "drjit")
# bench.compare.flip evaluates HDR-FLIP and bench.compare.ciede CIEDE2000 with Dr.Jit as an array library: their
# kernels compute on images and colours the caller passes in and render nothing, so they may import drjit (never
# mitsuba); every other comparison module neither.
ARRAY_LIBRARY = {"bench.compare.flip": {"drjit"}, "bench.compare.ciede": {"drjit"}}


TOOLS = TOOL_ROOMS


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in sorted(ROOT.rglob("*.py"))}


def imports(name: str) -> set[str]:
    """Every module ``name`` imports (``from package import submodule`` counts as the submodule)."""
    found = set()
    for node in ast.walk(ast.parse(MODULES[name].read_text())):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            found |= {f"{node.module}.{a.name}" for a in node.names if f"{node.module}.{a.name}" in MODULES}
    return found


def group(name: str) -> str:
    """The stage group a module belongs to: the longest listed prefix."""
    prefixes = [p for _, ps in STAGES for p in ps if name == p or name.startswith(p + ".")]
    if not prefixes:
        raise AssertionError(f"{name} belongs to no stage: add it to STAGES in {Path(__file__).name}")
    return max(prefixes, key=len)


def rank(name: str) -> int:
    g = group(name)
    return next(i for i, (_, ps) in enumerate(STAGES) if g in ps)


@pytest.mark.parametrize("name", sorted(MODULES))
def test_imports_only_earlier_stages(name):
    for target in sorted(t for t in imports(name) if t.split(".")[0] == "bench"):
        target = target if target in MODULES else target.rsplit(".", 1)[0]  # bench.x.y where y is a name
        assert rank(target) <= rank(name), f"{name} ({STAGES[rank(name)][0]}) imports {target} (later stage)"
        assert group(target) not in SIBLINGS.get(group(name), ()), f"{name} imports its sibling {target}"


@pytest.mark.parametrize("name", sorted(n for n in MODULES if group(n) in TOOLS))
def test_no_tool_imports_another_tool(name):
    for target in sorted(t for t in imports(name) if t.split(".")[0] == "bench"):
        target = target if target in MODULES else target.rsplit(".", 1)[0]
        other = group(target)
        assert other not in TOOLS or other == group(name), f"{name} imports {target}, of another tool ({other})"


def package(name: str) -> str:
    """The package a module belongs to: itself for a package's ``__init__``, else its parent."""
    return name if MODULES[name].name == "__init__.py" else name.rsplit(".", 1)[0]


def private_imports(name: str) -> list[tuple[str, str]]:
    """(module, private name) for every ``from module import _name`` in ``name`` (dunder names are not private)."""
    return [
        (node.module, alias.name)
        for node in ast.walk(ast.parse(MODULES[name].read_text()))
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0
        for alias in node.names
        if alias.name.startswith("_") and not alias.name.startswith("__")
    ]


@pytest.mark.parametrize("name", sorted(MODULES))
def test_no_module_imports_another_packages_private_names(name):
    for module, private in private_imports(name):
        owner = package(module) if module in MODULES else module.split(".")[0]
        assert owner == package(name), f"{name} imports {module}'s private name {private}"


@pytest.mark.parametrize("name", sorted(n for n in MODULES if group(n) in NO_RENDERING))
def test_the_comparison_renders_nothing(name):
    forbidden = set(RENDERERS) - ARRAY_LIBRARY.get(name, set())
    assert not {t.split(".")[0] for t in imports(name)} & forbidden, f"{name} imports a renderer"


def test_no_import_cycles():
    graph = {n: {t if t in MODULES else t.rsplit(".", 1)[0] for t in imports(n) if t.split(".")[0] == "bench"}
             for n in MODULES}  # fmt: skip
    graph = {n: {t for t in ts if t in MODULES and t != n} for n, ts in graph.items()}
    # A package's __init__ re-exports its modules: an edge from a module to its own package is how Python
    # resolves ``from bench.compare import stats``; it is not a cycle of meaning, so those edges are left out.
    graph = {n: {t for t in ts if not n.startswith(t + ".")} for n, ts in graph.items()}
    state: dict[str, int] = {}

    def visit(node: str, path: list[str]) -> None:
        state[node] = 1
        for nxt in graph[node]:
            if state.get(nxt) == 1:
                raise AssertionError("import cycle: " + " -> ".join([*path[path.index(nxt) :], nxt]))
            if nxt not in state:
                visit(nxt, [*path, nxt])
        state[node] = 2

    for n in sorted(graph):
        if n not in state:
            visit(n, [n])


def test_every_folder_is_a_stage():
    listed = {f.split(".")[0] for _, folders in FOLDERS for f in folders}
    folders = {p.name for p in ROOT.iterdir() if (p / "__init__.py").exists()}
    assert folders - listed == set(), "a folder of bench/ in no stage: add it to FOLDERS in " + Path(__file__).name


def test_only_entry_points_at_the_top():
    top = {f"bench.{p.stem}" for p in ROOT.glob("*.py") if p.name != "__init__.py"}
    assert top <= set(ENTRY_POINTS), f"modules at bench/'s top, no entry point: {sorted(top - set(ENTRY_POINTS))}"


def test_modules_stay_small():
    big = {n: len(p.read_text().splitlines()) for n, p in MODULES.items()}
    assert {n: lines for n, lines in big.items() if lines > 500} == {}


def test_the_layout_page_names_every_module():
    """docs/layout.md names every module of bench/ (a tool's modules may be listed in brackets after it)."""
    page = (ROOT.parent / "docs" / "layout.md").read_text()
    missing = []
    for name in MODULES:
        if name.endswith("__main__") or (
            MODULES[name].name == "__init__.py"
            and name != "bench"
            and any(f"`{m}`" in page for m in MODULES if m.startswith(name + "."))
        ):
            continue  # a package is named through its modules
        parent, _, leaf = name.rpartition(".")
        if f"`{name}`" not in page and not (parent.startswith("bench.tools.") and f"`{leaf}`" in page):
            missing.append(name)
    assert missing == [], f"docs/layout.md does not name: {', '.join(missing)}"
