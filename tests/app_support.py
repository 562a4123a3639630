"""Helpers for RobEthiApp's browser tests: Debian's Chromium driven by playwright, axe-core.

The browser is the system's ``chromium`` (``apt-get install chromium``);
playwright only drives it (``executable_path``) and never downloads one.
axe-core is the copy axe-playwright-python ships in its wheel.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
from agent_support import wait_for

PHONE = {"width": 390, "height": 844}
DESKTOP = {"width": 1280, "height": 800}
#: Where the browser tests write their screenshots: the system's temporary folder, so a
#: test run leaves the checkout as it found it (PNG bytes differ from run to run);
#: ``ROBETHICHOR_SCREENSHOTS=docs/app`` refreshes the phone screenshots of docs/overview.md.
SCREENSHOTS = Path(os.environ.get("ROBETHICHOR_SCREENSHOTS")
                   or Path(tempfile.gettempdir()) / "robethichor-screens")


def chromium_path() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


def require_chromium() -> None:
    """Skip the calling test module without playwright or Debian's Chromium.

    Called at a browser test module's top; the README's test command installs
    both, so in .ci/run nothing is skipped (the fresh-venv test checks that).
    """
    pytest.importorskip("playwright.sync_api")
    if chromium_path() is None:
        pytest.skip("Debian's chromium is not installed (apt-get install -y chromium)",
                    allow_module_level=True)


@contextmanager
def launched_chromium() -> Iterator[Any]:
    """Debian's Chromium under playwright, closed however the block ends."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=chromium_path(),
                                             args=["--no-sandbox"])
        try:
            yield browser
        finally:
            browser.close()


def paired_page(browser: Any, robot: Any, *, timeout_ms: int = 20000,
                **options: Any) -> tuple[Any, Any]:
    """A new browser context (``options`` as playwright's ``new_context``) paired with
    ``robot`` through its one-time pairing link, as a user's phone would be."""
    context = browser.new_context(**options)
    context.set_default_timeout(timeout_ms)
    page = context.new_page()
    page.goto(robot.expect(robot.http().get("/pairing"))["url"])
    with page.expect_navigation():
        page.get_by_role("button", name="Pair this browser").click()
    return context, page


def serious_violations(page: Any) -> list[str]:
    """axe-core's serious and critical violations on the current page, one line each."""
    from axe_playwright_python.sync_playwright import Axe

    results = Axe().run(page)
    found = []
    for violation in results.response["violations"]:
        if violation.get("impact") in ("serious", "critical"):
            targets = [node.get("target") for node in violation.get("nodes", ())][:3]
            found.append(f"{violation['id']} ({violation['impact']}): {targets}")
    return found


def tab_to(page: Any, selector: str, *, limit: int = 400) -> None:
    """Press Tab until the element matching ``selector`` has the focus (keyboard only)."""
    target = page.locator(selector)
    for _ in range(limit):
        page.keyboard.press("Tab")
        if target.evaluate("el => el === document.activeElement"):
            return
    raise AssertionError(f"{selector} never got the focus after {limit} Tab presses")


def wait_until(predicate: Any, *, timeout: float, what: str) -> Any:
    return wait_for(predicate, timeout=timeout, what=what, every=0.1)


def card_handle(page: Any, text: str) -> Any:
    """The draggable handle of the card whose disposition reads ``text``, on the card screen."""
    return page.locator("li.card .handle").filter(
        has=page.locator(".what", has_text=text)).first


def drag_card(page: Any, text: str, grade: int | None) -> None:
    """Drag the card ``text`` onto the level ``grade`` (``None``: back to "not sorted")."""
    level = page.locator(f"section.level[data-level='{'' if grade is None else grade}'] h3")
    card_handle(page, text).drag_to(level)


def page_height(page: Any) -> int:
    """The page's full height in CSS pixels (what a phone user scrolls through)."""
    return int(page.evaluate("() => document.documentElement.scrollHeight"))
