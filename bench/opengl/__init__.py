"""Real OpenGL (Mesa's OSMesa), the oracle: fixed-function and shader renders, programs, bindings, the pixel check."""
