"""Headless Chromium for the page tests (``browser.start``'s flags), a window of 1400 x 1000 at scale 1, the
console log kept, and every alert, confirm or prompt recorded in ``window.__dialogs`` instead of blocking."""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager

import browser
import pytest


@contextmanager
def chromium() -> Iterator:
    """A Selenium driver of headless Chromium for the block (the test fails when either is not installed)."""
    if missing := browser.missing():
        pytest.fail(f"{', '.join(missing)} not found: run `make setup` (it installs chromium and chromium-driver)")
    try:
        import selenium  # noqa: F401
    except ImportError:
        pytest.fail("selenium is not installed: run `make setup`")
    profile = tempfile.mkdtemp(prefix="report-test-chromium-")
    driver = browser.start(profile, ("--disable-gpu", "--window-size=1400,1000", "--force-device-scale-factor=1"),
                           {"goog:loggingPrefs": {"browser": "ALL"}})  # fmt: skip
    driver.execute_cdp_cmd(
        "Page.addScriptToEvaluateOnNewDocument",
        {
            "source": "window.__dialogs = [];"
            "for (const f of ['alert', 'confirm', 'prompt']) window[f] = (m) => { window.__dialogs.push(String(m)); };"
        },
    )
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)
