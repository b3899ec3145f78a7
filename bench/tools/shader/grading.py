"""The pytest plugin ``bench-glsl``: grade shader programs with pytest, as ``run-bench shader --program`` does.

Registered through the ``pytest11`` entry point ``bench-glsl`` (pyproject.toml),
so a course's tests can ask for the ``glsl_program`` fixture (``-p no:bench-glsl``
turns it off)::

    def test_my_shader(glsl_program):
        glsl_program.check("student/phong.toml", "point-sphere", "student/room.toml")

``check(PROGRAM_TOML, *SCENES, **options)`` renders each scene (a file, or the
name of a scene in ./scenes; none: all of them) through the program under Mesa
and compares it with GL's equation (``bench.tools.shader.check``).  When every scene
matches it returns the per-scene results (``results.json``'s entries); when one
differs the test fails with an AssertionError naming each scene that differs,
its share within the tolerance and the report, written into the test's
``tmp_path``.  Bad input (a bindings file, a shader that does not compile, an
unbound uniform) fails the test with the one-line message of the command.
Options: ``resolution`` ((width, height)) and ``specular`` override the scenes'.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from bench.base.messages import BadInput, one_line


@pytest.fixture
def glsl_program(tmp_path: Path) -> GlslProgram:
    """A grader of shader programs whose reports go into the test's ``tmp_path``."""
    return GlslProgram(tmp_path / "glsl-program")


class GlslProgram:
    """``check`` a program (a bindings file, ``bench.opengl.program``) on scenes; see the module docstring."""

    def __init__(self, out: Path) -> None:
        self.out = out

    def check(
        self, program: str | Path, *scenes: str | Path, resolution: tuple[int, int] | None = None,
        specular: str | None = None,
    ) -> dict[str, dict[str, Any]]:  # fmt: skip
        """The per-scene results when the program matches GL's equation on every scene (module docstring)."""
        try:
            program, checks = self._checks(Path(program), [str(s) for s in scenes], resolution, specular)
        except (BadInput, OSError) as err:  # OSError: a scene file that is missing
            pytest.fail(one_line(err), pytrace=False)
        from bench.report.format import share
        from bench.tools.shader.check import program_listing
        from bench.tools.shader.page import write_report

        self.out.mkdir(parents=True, exist_ok=True)
        write_report(self.out, checks, str(program.path), program_listing(program))
        results = {c.stem: c.numbers() for c in checks}
        differs = [f"{stem} ({share(n['within_tolerance'])} within the tolerance)"
                   for stem, n in results.items() if not n["passed"]]  # fmt: skip
        if differs:
            raise AssertionError(f"{program.path} differs from GL's equation on {', '.join(differs)}; report: "
                                 f"{self.out / 'index.html'}")  # fmt: skip
        return results

    @staticmethod
    def _checks(path: Path, names: list[str], resolution, specular) -> tuple[Any, list]:
        from bench.opengl.program import load_program
        from bench.opengl.program_render import check_program
        from bench.scene import load_scene, with_overrides
        from bench.scene.loader import resolve_scenes
        from bench.tools.shader.check import check_light_counts, check_scene

        program = load_program(path)
        paths = resolve_scenes(names)
        scenes = [with_overrides(load_scene(p), resolution=resolution, specular=specular) for p in paths]
        check_light_counts(paths, scenes)
        check_program(program, scenes)
        return program, [check_scene(scene, p.stem, program) for p, scene in zip(paths, scenes)]
