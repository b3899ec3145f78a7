"""The base every stage stands on: the Dr.Jit variant, files, messages, limits, term names."""
