"""Headless Chromium driven by Selenium (the test extra), as the browser tests and the lab's latency start it: a fresh
profile, no network features."""

from __future__ import annotations

from pathlib import Path

CHROMIUM = Path("/usr/bin/chromium")
CHROMEDRIVER = Path("/usr/bin/chromedriver")
FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-dev-shm-usage",
)


def missing() -> list[str]:
    """The browser's files that are not installed (``make setup`` installs chromium and chromium-driver)."""
    return [str(p) for p in (CHROMIUM, CHROMEDRIVER) if not p.exists()]


def start(profile: str, flags: tuple[str, ...] = (), capabilities: dict | None = None):
    """A Chromium WebDriver on the profile folder ``profile`` with ``FLAGS`` and ``flags``."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)
    for flag in (*FLAGS, *flags, f"--user-data-dir={profile}"):
        options.add_argument(flag)
    for name, value in (capabilities or {}).items():
        options.set_capability(name, value)
    return webdriver.Chrome(service=Service(str(CHROMEDRIVER)), options=options)
