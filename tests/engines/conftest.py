"""The ``threejs`` fixture: ``render_threejs`` with one Chromium for the whole session, or a skip with the reason."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import pytest

from engines.threejs_oracle import ThreeRender, close_threejs, render_threejs, threejs_available


@pytest.fixture(scope="session")
def threejs() -> Iterator[Callable[[dict], ThreeRender]]:
    """``render_threejs``, its Chromium and page server closed at the session's end; skips where it cannot run."""
    if reason := threejs_available():
        pytest.skip(reason)
    try:
        yield render_threejs
    finally:
        close_threejs()
