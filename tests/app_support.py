"""Helpers for RobEthiApp's browser tests: Debian's Chromium driven by playwright, axe-core.

The browser is the system's ``chromium`` (``apt-get install chromium``);
playwright only drives it (``executable_path``) and never downloads one.
axe-core is the copy axe-playwright-python ships in its wheel.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
from agent_support import wait_for

PHONE = {"width": 390, "height": 844}
DESKTOP = {"width": 1280, "height": 800}
#: Where the browser tests write their screenshots, only when asked:
#: ``ROBETHICHOR_SCREENSHOTS=docs/app`` refreshes the phone screenshots of docs/overview.md
#: and docs/app.md. A plain run takes none: no test asserts anything of a picture, a
#: full-page one costs a quarter of a second on a busy machine, and the checkout stays as
#: it was (PNG bytes differ from run to run).
SCREENSHOTS = os.environ.get("ROBETHICHOR_SCREENSHOTS") or None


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
                init_script: str | None = None, **options: Any) -> tuple[Any, Any]:
    """A new browser context (``options`` as playwright's ``new_context``) paired with
    ``robot`` through a one-time pairing code, and a blank page of it.

    The context redeems the code with its own request (``context.request``, whose
    cookie jar is the context's), the one-field post the pairing page's button sends,
    instead of loading that page and clicking: test_app_browser.py walks the pairing
    page (by pointer and by keyboard, axe on it); the other modules need only the
    session, and the page load and navigation cost a second on a busy machine.
    The post carries the ``Accept-Language`` the context's pages send (playwright
    makes Chromium send the ``locale`` as it is), from which pairing sets the
    session's language. ``init_script`` runs in every document the page then opens.
    """
    context = browser.new_context(**options)
    context.set_default_timeout(timeout_ms)
    if init_script:
        context.add_init_script(init_script)
    base, code = robot.expect(robot.http().get("/pairing"))["url"].split("/app/pair?code=")
    language = {"Accept-Language": options["locale"]} if "locale" in options else {}
    answer = context.request.post(base + "/app/pair", form={"code": code}, headers=language,
                                  max_redirects=0)
    assert answer.status == 303, (answer.status, answer.text()[:300])
    return context, context.new_page()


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


#: How many Tab stops ``el`` lies ahead of the focused element: 0 when ``el`` has the
#: focus, -1 when that cannot be told (the focus on no element, so Chromium's starting
#: point is unknown; ``el`` behind the focus; a positive ``tabindex``). One stop per
#: radio group (its checked radio, else its first), as Chromium moves.
_STOPS_AHEAD = """el => {
  if (el === document.activeElement) return 0;
  const radio = e => e.matches('input[type=radio]') && e.name;
  const stops = [...document.querySelectorAll(
      'a[href], button, input, select, textarea, summary, [tabindex]')].filter(e => {
    if (e.matches(':disabled, input[type=hidden], [tabindex^="-"]') || e.closest('[inert]'))
      return false;
    if (getComputedStyle(e).visibility !== 'visible' || !e.getClientRects().length) return false;
    if (!radio(e)) return true;
    const group = [...document.getElementsByName(e.name)].filter(
      r => radio(r) && r.form === e.form);
    return e === (group.find(r => r.checked) || group[0]);
  });
  if (stops.some(e => Number(e.getAttribute('tabindex')) > 0)) return -1;
  const from = stops.indexOf(document.activeElement), at = stops.indexOf(el);
  return from < 0 || at <= from ? -1 : at - from;
}"""


def tab_to(page: Any, selector: str, *, limit: int = 400) -> None:
    """Press Tab until the element matching ``selector`` has the focus (keyboard only).

    Only real Tab presses move the focus, and only the focus on the element ends
    the walk. Between two looks at the focus the walk presses Tab as many times,
    less one, as the page's tab stops say the element lies ahead (``_STOPS_AHEAD``),
    instead of looking after every press: a look costs a round trip to the browser
    too. Where the stops cannot tell, or told wrong, it looks after every press.
    """
    target = page.locator(selector)
    presses = 0
    while presses < limit:
        ahead = target.evaluate(_STOPS_AHEAD)
        if ahead == 0:
            return
        for _ in range(min(max(1, ahead - 1), limit - presses)):
            page.keyboard.press("Tab")
            presses += 1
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


def screenshot(page: Any, name: str) -> None:
    """The whole page as ``<name>.png`` in ``$ROBETHICHOR_SCREENSHOTS``; nothing when unset."""
    if SCREENSHOTS is None:
        return
    folder = Path(SCREENSHOTS)
    folder.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(folder / f"{name}.png"), full_page=True)


def page_height(page: Any) -> int:
    """The page's full height in CSS pixels (what a phone user scrolls through)."""
    return int(page.evaluate("() => document.documentElement.scrollHeight"))
