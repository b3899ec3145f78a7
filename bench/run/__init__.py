"""A run: a scene computed (``scene``), its files written (``outputs``), and what every command shares."""
