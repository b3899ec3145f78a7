"""Fitting GL's numbers through the kernel by AD: the parameters, the loss and the solver (``run-bench fit``, the
port of ``run-bench export``).

``parameters`` what may be fitted, by scene key, and its reparametrisation; ``objective`` GL's image against a
target, with its Jacobian by forward-mode AD; ``solve`` Levenberg-Marquardt on it.  They sit below the tools so that
every tool that fits (``bench.tools.fit``, ``bench.tools.export``) uses the one solver.
"""
