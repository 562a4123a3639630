"""The live negotiation history in a real Chromium: server-sent events, and the fallback.

Two robots on real Zenoh; Bob's phone has "My negotiations" open. Alice's
robot negotiates with Bob's through the operator's API; the finished
negotiation must reach Bob's open page as a server-sent event, with no poll
(no request to ``/app/negotiations/live``). The latency from the operator's
answer to the page's change is measured in the browser and printed; the
wait is bounded generously, so a busy machine cannot make it flaky (the 1 s
figure is the printed measurement). Without ``EventSource`` (an old browser)
the page polls instead and still shows the next negotiation.
"""

from __future__ import annotations

import time

import pytest
from agent_support import agent_pair, configure
from app_support import (
    PHONE,
    paired_page,
    require_chromium,
    serious_violations,
)

pytestmark = [pytest.mark.slow, pytest.mark.network]

require_chromium()

#: How long the test waits for the page to change: generous, never a timing assert.
PATIENCE_MS = 20000
#: Records the time of the first change of the history (the browser's clock is the host's).
WATCH = """() => {
  const region = document.querySelector('#history');
  window.__changed = null;
  new MutationObserver(() => { if (window.__changed === null) window.__changed = Date.now(); })
    .observe(region, {childList: true, subtree: true});
}"""


@pytest.fixture(scope="module")
def robots():
    with agent_pair(("robot-a", "robot-b")) as (a, b):
        configure(a, "A", "airport")
        configure(b, "B", "airport")
        yield a, b


def _bob_page(browser, robot_b, *, init_script: str | None = None):
    return paired_page(browser, robot_b, init_script=init_script, viewport=PHONE,
                       is_mobile=True, has_touch=True, locale="en-GB")


def _negotiate(robot_a) -> tuple[float, float, str]:
    """Alice's robot negotiates with Bob's; (sent, answered) on the host's clock, the id."""
    sent = time.time()
    record = robot_a.expect(robot_a.http().post(
        "/negotiations", json={"peer": "robot-b", "resource": "elevator"}))
    return sent, time.time(), record["id"]


def test_a_finished_negotiation_reaches_an_open_page_by_server_sent_events(robots, browser):
    robot_a, robot_b = robots
    context, page = _bob_page(browser, robot_b)
    try:
        polls: list[str] = []
        page.on("request", lambda r: polls.append(r.url) if "/negotiations/live" in r.url
                else None)
        page.goto(robot_b.url + "/app/negotiations")
        page.wait_for_selector("#history[data-live-mode='sse']")
        before = page.locator("article.negotiation").count()
        page.evaluate(WATCH)
        sent, answered, nid = _negotiate(robot_a)
        page.wait_for_selector(f"article.negotiation[data-id='{nid}']", timeout=PATIENCE_MS)
        changed = page.evaluate("() => window.__changed") / 1000
        assert page.locator("article.negotiation").count() == before + 1
        assert polls == []  # delivered by the stream, not by a poll
        assert page.locator("#history").get_attribute("data-live-mode") == "sse"
        found = serious_violations(page)
        assert not found, found
        print(f"SSE: page changed {1000 * (changed - answered):.0f} ms after the operator's "
              f"answer ({1000 * (changed - sent):.0f} ms after the request, negotiation "
              f"included)")
        # A second one on the same stream: the stream stays open after an event.
        page.evaluate(WATCH)
        _, answered, nid = _negotiate(robot_a)
        page.wait_for_selector(f"article.negotiation[data-id='{nid}']", timeout=PATIENCE_MS)
        changed = page.evaluate("() => window.__changed") / 1000
        print(f"SSE, second: {1000 * (changed - answered):.0f} ms after the answer")
        assert polls == []
    finally:
        context.close()


def test_without_event_source_the_page_polls_and_stays_live(robots, browser):
    robot_a, robot_b = robots
    context, page = _bob_page(browser, robot_b, init_script="delete window.EventSource;")
    try:
        page.goto(robot_b.url + "/app/negotiations")
        page.wait_for_selector("#history[data-live-mode='poll']")
        with page.expect_response(lambda r: "/negotiations/live" in r.url) as polled:
            pass
        assert polled.value.status == 200
        _, _, nid = _negotiate(robot_a)
        page.wait_for_selector(f"article.negotiation[data-id='{nid}']", timeout=PATIENCE_MS)
    finally:
        context.close()


def test_the_event_stream_needs_a_paired_session(robots):
    _, robot_b = robots
    answer = robot_b.http().get("/app/negotiations/events")
    assert answer.status_code == 401
    assert "text/event-stream" not in answer.headers.get("content-type", "")


# -- the stream on an in-process connector (real uvicorn, no browser) -----------------------


def _first_event(lines_of) -> list[str]:
    """The lines of the stream's first event (up to its blank line).

    ``lines_of`` is the stream's one line iterator: dropping an httpx iterator
    closes its response, so the test keeps reading the same one.
    """
    lines: list[str] = []
    for line in lines_of:
        if not line and lines:
            return lines
        if line:
            lines.append(line)
    raise AssertionError(f"the stream ended before its first event: {lines}")


def test_a_stream_outlives_the_body_deadline_and_too_many_streams_poll(monkeypatch):
    import httpx
    from bounds_support import connector

    from robethichor.agent import _connector
    from robethichor.app import _live

    monkeypatch.setattr(_connector, "BODY_TIMEOUT", 0.5)
    monkeypatch.setattr(_live, "MAX_STREAMS", 2)
    with connector("live") as served:
        browser, _ = served.paired()
        patient = httpx.Timeout(30, read=2.5)
        try:
            with browser.stream("GET", "/app/negotiations/events", timeout=patient) as first, \
                    browser.stream("GET", "/app/negotiations/events", timeout=patient) as second:
                assert first.headers["content-type"].startswith("text/event-stream")
                first_lines, second_lines = first.iter_lines(), second.iter_lines()
                lines = _first_event(first_lines)
                assert "event: history" in lines and any(x.startswith("retry:") for x in lines)
                _first_event(second_lines)
                # A third stream on the same robot is refused: its page polls instead.
                assert browser.get("/app/negotiations/events").status_code == 503
                # Five body deadlines later the stream is still open: a read waits, and
                # times out, instead of finding the response ended.
                with pytest.raises(httpx.ReadTimeout):
                    for _ in first_lines:
                        pass
        finally:
            browser.close()
