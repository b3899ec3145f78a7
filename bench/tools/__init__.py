"""The subcommands beside the run: perf, shader, compare-image, sweep, fit, lab, import, export (none imports
another)."""
