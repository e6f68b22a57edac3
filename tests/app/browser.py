"""A live app server in a thread and Debian's Chromium driven by Playwright."""

from __future__ import annotations

import shutil
from typing import Any

CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "chrome")


def chromium() -> str | None:
    for name in CHROMIUM_NAMES:
        path = shutil.which(name)
        if path:
            return path
    return None


class Console:
    """Collects a page's console errors and uncaught exceptions."""

    def __init__(self, page: Any) -> None:
        self.errors: list[str] = []
        page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: self.errors.append(str(e)))


def open_page(browser: Any, url: str) -> tuple[Any, Console]:
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    console = Console(page)
    page.goto(url)
    page.wait_for_function("Number(document.body.dataset.shown || 0) >= 1", timeout=60_000)
    return page, console


def settle(page: Any) -> None:
    """Wait until the page shows the newest thing it asked for."""
    page.wait_for_function("Number(document.body.dataset.shown || 0) === window.deadtime.seq",
                           timeout=30_000)
