"""Analyses of both sides at once: the equivalence proof, the error ladder, calibrated figures, what dominates."""
