"""The uniform contract between the testbench and a fragment shader: what it may declare, and the values it gets.

A shader run by ``run-bench shader`` may use GL's built-in state and the
contract's uniforms: ``light_count`` and each switch of
``bench.gl.glsl.SWITCHES``.  ``check_uniforms`` refuses any other active
uniform (``ShaderError``: bind a program's own uniforms with ``--program``),
``set_uniforms`` gives the contract's values for a scene
(``contract_values``); ``bench.opengl.program_render`` serves programs with
their own interface from the same contract.
"""

from __future__ import annotations

from types import SimpleNamespace

from bench.base.messages import BadInput
from bench.gl.glsl import SWITCHES
from bench.scene.model import Scene


class ShaderError(BadInput, RuntimeError):
    """A shader does not compile, or the program does not link; the message is the compiler's first line."""

    def __init__(self, stage: str, log: str) -> None:
        lines = [line.strip() for line in log.splitlines() if line.strip()]
        self.stage = stage
        self.log = log
        super().__init__(f"{stage}: {lines[0] if lines else 'failed (the compiler gave no message)'}")


def active_uniforms(g: SimpleNamespace, program: int) -> list[tuple[str, int]]:
    """(GL name, GL type) of every active uniform of ``program``, an array's elements one by one (``w[0]``, ...)."""
    GL, out = g.GL, []
    for index in range(GL.glGetProgramiv(program, GL.GL_ACTIVE_UNIFORMS)):
        name, size, kind = GL.glGetActiveUniform(program, index)
        name = name.decode() if isinstance(name, bytes) else str(name)
        if int(size) > 1 and name.endswith("[0]"):
            out += [(f"{name[:-3]}[{k}]", int(kind)) for k in range(int(size))]
        else:
            out.append((name, int(kind)))
    return out


def contract_values(scene: Scene) -> dict[str, int]:
    """The contract's uniforms for ``scene``: ``light_count`` and each switch of ``bench.gl.glsl.SWITCHES``."""
    model = scene.light_model
    switches = {
        "local_viewer": model.local_viewer,
        "two_side": model.two_side,
        "separate_specular": model.separate_specular,
        "clamp_color": model.clamp,
        "phong_specular": model.specular == "phong",
    }
    assert set(switches) == set(SWITCHES)
    return {"light_count": len(scene.lights), **{k: int(v) for k, v in switches.items()}}


def contract_types(g: SimpleNamespace) -> dict[str, tuple[int, str]]:
    """The contract's uniforms: name -> (GL type, its GLSL name)."""
    GL = g.GL
    return {"light_count": (GL.GL_INT, "int"), **{name: (GL.GL_BOOL, "bool") for name in SWITCHES}}


def set_uniforms(g: SimpleNamespace, program: int, scene: Scene) -> None:
    """The contract's uniforms the program uses (location -1: not declared, or not used)."""
    for name, value in contract_values(scene).items():
        location = g.GL.glGetUniformLocation(program, name)
        if location >= 0:
            g.GL.glUniform1i(location, value)


def check_uniforms(g: SimpleNamespace, program: int) -> None:
    """ShaderError unless every active uniform is GL's built-in state or one of the contract's, of its type."""
    kinds = contract_types(g)
    outside = []
    for name, kind in active_uniforms(g, program):
        if name.startswith("gl_"):
            continue
        if name not in kinds:
            outside.append(name)
        elif kind != kinds[name][0]:
            raise ShaderError("uniforms", f"{name} must be declared 'uniform {kinds[name][1]} {name};'")
    if outside:
        raise ShaderError(
            "uniforms",
            f"{', '.join(outside)} {'is' if len(outside) == 1 else 'are'} not the contract's (light_count, "
            f"{', '.join(SWITCHES)} and GL's built-in state), so nothing would set "
            f"{'it' if len(outside) == 1 else 'them'}: bind the program's own uniforms with run-bench shader "
            "--program PROGRAM.toml",
        )
