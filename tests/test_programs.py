"""``run-bench shader --program``: a user's own GLSL program, in its own interface, against GL's equation.

The examples in ``examples/programs`` are written in the two interfaces people
use: the tutorial's GLSL 1.20 world-space style (its own attribute, varying and
matrix names, the light and the materials as constants in the shader) and GLSL
330 core with struct uniforms and a sampler2D colour.  Written to GL's
equation, both match the kernel within the contract mode's tolerance; a
soft-edged spot does not.  Every mistake in a bindings file is one line naming
the file and the uniform or key, exit 2, before anything renders.
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from bench.tools.shader import main

ROOT = Path(__file__).parent.parent
PROGRAMS = ROOT / "examples" / "programs"
MATERIALS = PROGRAMS / "materials" / "materials.toml"
MATERIALS_SCENE = PROGRAMS / "materials" / "sphere-and-floor.toml"


def run(tmp_path: Path, *args: str | Path) -> tuple[int, dict | None]:
    out = tmp_path / "out"
    try:
        status = main([*map(str, args), "--out", str(out), "--spp", "0", "--quiet"])
    except SystemExit as exit:  # argparse's errors
        return int(exit.code), None
    results = out / "results.json"
    return status, json.loads(results.read_text()) if results.exists() else None


def copy_example(tmp_path: Path, name: str) -> Path:
    """The example folder ``name`` copied under ``tmp_path``, to edit."""
    return Path(shutil.copytree(PROGRAMS / name, tmp_path / name))


@pytest.mark.parametrize(("program", "scene"), [
    ("world-space/two-sided.toml", "world-space/cards.toml"),
    ("materials/materials.toml", "materials/sphere-and-floor.toml"),
])  # fmt: skip
def test_programs_in_their_own_interface_match(tmp_path, program, scene):
    status, results = run(tmp_path, "--program", PROGRAMS / program, PROGRAMS / scene)
    (numbers,) = results["scenes"].values()
    assert status == 0, numbers
    assert numbers["within_tolerance"] == 1.0 and numbers["interior_pixels"] > 5000
    assert numbers["max_abs_difference"] < 2e-5  # float32 arithmetic, as the contract mode's example (README)


def test_the_bindings_as_set_are_in_the_results(tmp_path):
    _, results = run(tmp_path, "--program", MATERIALS, MATERIALS_SCENE)
    bindings = results["scenes"]["sphere-and-floor"]["bindings"]
    assert bindings["light.position"] == [2.0, 2.5, 2.0]  # a vec3 takes a position's first three components
    assert bindings["light.quadratic"] == [pytest.approx(0.032)]
    assert np.allclose(bindings["viewPos"], [0.0, 1.0, 5.0])
    assert np.allclose(bindings["normalMatrix"], np.eye(3)) and np.allclose(bindings["model"], np.eye(4))
    # per shape: the sphere's material, then the floor's
    assert bindings["material.shininess"] == [[32.0], [0.0]]
    assert np.allclose(bindings["material.diffuse"], [[0.8, 0.25, 0.2, 1.0], [0.3, 0.35, 0.5, 1.0]])


def test_a_soft_edged_spot_differs_from_gls_spot(tmp_path):
    status, results = run(tmp_path, "--program", PROGRAMS / "soft-spot" / "soft-spot.toml",
                          PROGRAMS / "soft-spot" / "spot-floor.toml")  # fmt: skip
    numbers = results["scenes"]["spot-floor"]
    assert status == 1 and numbers["within_tolerance"] < 0.95
    assert numbers["bindings"]["light.outerCutOff"] == [pytest.approx(math.cos(math.radians(25.0)), rel=1e-7)]


def refused(tmp_path, capsys, *args) -> str:
    status, results = run(tmp_path, *args)
    err = capsys.readouterr().err
    assert status == 2 and results is None and not (tmp_path / "out").exists(), err
    assert err.count("\n") == 1, err
    return err.strip()


def test_an_unbound_struct_member_is_refused_naming_it(tmp_path, capsys):
    folder = copy_example(tmp_path, "materials")
    toml = folder / "materials.toml"
    toml.write_text(toml.read_text().replace('"light.constant" = "lights[0].constant_attenuation"\n', ""))
    assert refused(tmp_path, capsys, "--program", toml, MATERIALS_SCENE) == (
        f"run-bench shader: {toml}: uniforms: light.constant (float) is used by the program but not bound: bind "
        "it in [uniforms] to a matrix, a scene key or a number"
    )


def test_a_struct_uniform_in_the_contract_mode_is_refused_naming_it(tmp_path, capsys):
    frag = tmp_path / "struct.frag"
    frag.write_text("#version 120\nstruct Light { vec3 position; float constant; };\nuniform Light light;\n"
                    "void main() { gl_FragColor = vec4(light.position * light.constant, 1.0); }\n")  # fmt: skip
    line = refused(tmp_path, capsys, frag, "point-sphere")
    assert line.startswith(f"run-bench shader: {frag}: uniforms: light.position, light.constant are not the "
                           "contract's (light_count, ")  # fmt: skip
    assert line.endswith("bind the program's own uniforms with run-bench shader --program PROGRAM.toml")


@pytest.mark.parametrize(("old", "new", "message"), [
    ('"lights[0].position"', '"lights[3].position"',
     "uniforms.light.position: lights[3].position: the scene has 1 light(s): lights[0] to lights[0]"),
    ('viewPos = "camera.eye"', 'viewPos = "view"', "uniforms.viewPos: a 4 x 4 matrix cannot fill a vec3"),
    ('"material.shininess" = "material.shininess"', '"material.shininess" = [1.0, 2.0]',
     "uniforms.material.shininess: a value of 2 number(s) cannot fill a float"),
    ('viewPos = "camera.eye"', 'viewPos = "camera.up"', "uniforms.viewPos: 'camera.up': not a matrix"),
    ('viewPos = "camera.eye"', "viewPos = true", "uniforms.viewPos: expected a matrix name, a scene key"),
    ('output = "FragColor"', 'output = "FragColor"\nshaders = 2', "'shaders': not a key of a bindings file"),
])  # fmt: skip
def test_a_binding_that_cannot_fill_its_uniform_is_refused(tmp_path, capsys, old, new, message):
    folder = copy_example(tmp_path, "materials")
    toml = folder / "materials.toml"
    assert old in toml.read_text()
    toml.write_text(toml.read_text().replace(old, new))
    line = refused(tmp_path, capsys, "--program", toml, MATERIALS_SCENE)
    assert line.startswith(f"run-bench shader: {toml}: {message}"), line


def test_missing_files_malformed_toml_and_compile_errors_are_refused(tmp_path, capsys):
    assert refused(tmp_path, capsys, "--program", tmp_path / "none.toml", MATERIALS_SCENE) == (
        f"run-bench shader: {tmp_path / 'none.toml'}: no such program file"
    )
    folder = copy_example(tmp_path, "materials")
    toml = folder / "materials.toml"
    (folder / "materials.fs").unlink()
    assert refused(tmp_path, capsys, "--program", toml, MATERIALS_SCENE) == (
        f"run-bench shader: {toml}: fragment: no such shader file: {folder / 'materials.fs'}"
    )
    shutil.copy(PROGRAMS / "materials" / "materials.fs", folder)
    (folder / "materials.vs").write_text("#version 330 core\nvoid main() { gl_Position = vec4(oops); }\n")
    line = refused(tmp_path, capsys, "--program", toml, MATERIALS_SCENE)
    assert line.startswith(f"run-bench shader: {toml}: {folder / 'materials.vs'}: vertex shader: 0:2("), line
    toml.write_text("vertex = \n")
    assert refused(tmp_path, capsys, "--program", toml, MATERIALS_SCENE).startswith(
        f"run-bench shader: {toml}: malformed TOML"
    )


def test_a_binding_the_program_does_not_use_is_a_warning(tmp_path, capsys):
    folder = copy_example(tmp_path, "materials")
    toml = folder / "materials.toml"
    toml.write_text(toml.read_text().replace("[uniforms]\n", '[uniforms]\nunused = "camera.eye"\n'))
    status, _ = run(tmp_path, "--program", toml, MATERIALS_SCENE)
    assert status == 0
    warning = f"{toml}: uniforms.unused: the program has no active uniform unused (compilers remove unused uniforms)"
    assert capsys.readouterr().err == f"run-bench shader: warning: {warning}: not set\n"


def test_neither_frag_nor_program_is_refused(tmp_path, capsys):
    assert refused(tmp_path, capsys).startswith("run-bench shader: FRAG: give a fragment shader, or your own")
