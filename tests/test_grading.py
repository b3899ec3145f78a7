"""The pytest plugin ``bench-glsl`` (``bench.tools.shader.grading``): a course grades shader programs with pytest.

Run on test files of its own with ``pytester``: a program that matches passes
and returns its results; one that differs fails naming the scene, its share
within the tolerance and the report; bad input fails with the command's line.
"""

from __future__ import annotations

from pathlib import Path

pytest_plugins = ["pytester"]

ROOT = Path(__file__).parent.parent
PROGRAMS = ROOT / "examples" / "programs"

GRADED = f"""
def test_materials(glsl_program):
    results = glsl_program.check({str(PROGRAMS / "materials" / "materials.toml")!r},
                                 {str(PROGRAMS / "materials" / "sphere-and-floor.toml")!r}, resolution=(64, 64))
    assert results["sphere-and-floor"]["passed"] and results["sphere-and-floor"]["within_tolerance"] == 1.0

def test_soft_spot(glsl_program):
    glsl_program.check({str(PROGRAMS / "soft-spot" / "soft-spot.toml")!r},
                       {str(PROGRAMS / "soft-spot" / "spot-floor.toml")!r}, resolution=(64, 64))

def test_missing(glsl_program):
    glsl_program.check("no-such-program.toml", "point-sphere")
"""


def test_the_fixture_passes_a_match_and_fails_a_difference_and_bad_input(pytester):
    pytester.makepyfile(test_course=GRADED)
    result = pytester.runpytest("-q", "-p", "no:cacheprovider")
    result.assert_outcomes(passed=1, failed=2)
    text = result.stdout.str()
    assert (
        "soft-spot.toml differs from GL's equation on spot-floor (" in text
        and "within the tolerance); report: " in text
    )
    report = text.split("within the tolerance); report: ")[1].split()[0]
    assert Path(report).is_file() and "glsl-program" in report  # in the test's tmp_path
    assert "no-such-program.toml: no such program file" in text
