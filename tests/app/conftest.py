"""Settings for the app's tests: one Chromium.

The questionnaire's fits run BLAS on one thread by themselves
(robethichor/app/_questionnaire.py, ``_one_blas_thread``): the tests and the
agents they start no longer need ``OPENBLAS_NUM_THREADS`` set for them.

The browser tests' ``browser`` is one Debian Chromium for as many of this
folder's modules as a worker runs one after another: launching it costs a
second or more each time, and every test opens its own contexts (cookies,
storage, viewport, locale), which is what keeps tests apart. It is closed
before the first test that does not use it in another module, because
playwright's sync API keeps an event loop running on the thread while it is
open and ``asyncio.run`` refuses to start beside it; also when the session
ends, and a browser that has gone away is launched again.
"""

from __future__ import annotations

import contextlib
from typing import Any

import pytest


class _SharedChromium:
    """A launched Chromium kept between modules, closed on request."""

    def __init__(self) -> None:
        self._stack: contextlib.ExitStack | None = None
        self._browser: Any = None

    def get(self) -> Any:
        if self._browser is not None and not self._browser.is_connected():
            self.close()
        if self._browser is None:
            from app_support import launched_chromium

            stack = contextlib.ExitStack()
            self._browser = stack.enter_context(launched_chromium())
            self._stack = stack
        return self._browser

    def close(self) -> None:
        stack, self._stack, self._browser = self._stack, None, None
        if stack is not None:
            stack.close()


_CHROMIUM = _SharedChromium()


@pytest.fixture(scope="module")
def browser() -> Any:
    """Debian's Chromium under playwright, shared with the next modules that use one."""
    return _CHROMIUM.get()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_teardown(item: pytest.Item, nextitem: pytest.Item | None) -> Any:
    yield  # the item's fixtures are torn down, its module's too when nextitem is elsewhere
    if nextitem is None or (nextitem.path != item.path
                            and "browser" not in getattr(nextitem, "fixturenames", ())):
        _CHROMIUM.close()


def pytest_sessionfinish(session: pytest.Session) -> None:
    _CHROMIUM.close()
