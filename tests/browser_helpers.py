"""Headless Chromium helpers shared by the browser tests: launch, open a live viewer, act as a user.

:func:`move_slider` types a value into a dat.gui slider's number box and presses Enter, so the
value goes through the slider's ``onChange`` callback exactly as when a person does it;
:func:`click_button` clicks a button's row. :func:`wait_until` polls a Python-side condition.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator

import pytest

from nvc_pin.viz.browser import ChromiumNotFound, find_chromium

#: flags that make Debian's chromium render WebGL headless (see DESIGN.md)
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
        "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run"]


def chromium_or_skip() -> str:
    """The Chromium executable (the calling test is skipped, with the reason, when there is none)."""
    try:
        return find_chromium()
    except ChromiumNotFound as exc:
        pytest.skip(str(exc))


@contextlib.contextmanager
def launched_browser() -> Iterator[object]:
    """Headless Chromium through Playwright, closed on exit (skips when either is missing)."""
    sync_api = pytest.importorskip("playwright.sync_api", reason="the playwright Python package is not installed")
    chromium = chromium_or_skip()
    with sync_api.sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium, args=ARGS)
        try:
            yield browser
        finally:
            browser.close()


def open_live_viewer(browser, url: str, controls: tuple[str, ...] = (), timeout_ms: int = 30_000):
    """A page on a live Meshcat server's ``url``: its websocket open, ``controls`` drawn, and the
    control panel opened (meshcat starts with it closed) by a click on "Open Controls"."""
    page = browser.new_page(viewport={"width": 1000, "height": 900})
    page.goto(url)
    page.wait_for_function(
        "(names) => window.viewer && viewer.connection && viewer.connection.readyState === 1"
        " && names.every((n) => n in viewer.gui_controllers)", arg=list(controls), timeout=timeout_ms)
    if page.evaluate("viewer.gui.closed"):
        page.click("text=Open Controls")
        page.wait_for_function("!viewer.gui.closed", timeout=timeout_ms)
    return page


def _control_row(page, name: str):
    """The dat.gui row (``li``) of control ``name``."""
    handle = page.evaluate_handle(
        "(n) => { const c = viewer.gui_controllers[n]; return c ? c.__li : null; }", name)
    row = handle.as_element()
    if row is None:
        raise AssertionError(f"the page has no control {name!r}")
    return row


def move_slider(page, name: str, value: float) -> None:
    """Type ``value`` into slider ``name``'s number box and press Enter (its ``onChange`` fires)."""
    box = _control_row(page, name).query_selector("input")
    if box is None:
        raise AssertionError(f"control {name!r} is not a slider")
    box.fill(repr(float(value)))
    box.press("Enter")


def click_button(page, name: str) -> None:
    """Click button ``name``'s row, as a user does."""
    _control_row(page, name).click()


def slider_value(page, name: str) -> float:
    """The value slider ``name`` shows in the page."""
    return float(page.evaluate("(n) => viewer.gui_controllers[n].getValue()", name))


def wait_until(condition: Callable[[], object], timeout: float = 10.0, interval: float = 0.05) -> object:
    """Poll ``condition()`` until it is truthy (returned) or ``timeout`` [s] passes (returns the last value)."""
    deadline = time.monotonic() + timeout
    while True:
        result = condition()
        if result or time.monotonic() > deadline:
            return result
        time.sleep(interval)
