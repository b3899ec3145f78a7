"""The self-contained HTML report: an index page with a card per scene, and one page per scene.

``pages`` writes the files (``write_report``), ``views`` builds what each page
shows, ``charts`` draws the inline SVG charts (with ``svg``'s elements and axes),
``images`` the PNGs and colour maps, ``format`` the numbers; the Jinja templates
are in ``templates/``, rendered by ``kit``, which also holds the pieces of the
tools' pages (figures, error maps, tables).
"""

from bench.report.pages import write_report

__all__ = ["write_report"]
