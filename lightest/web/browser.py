"""A headless Chromium on a ``lightest web`` page, through selenium (the dev extra): what the
tests and ``make demo`` read back from the page and the pictures they take of it.

WebGL runs on SwiftShader (``--use-angle=swiftshader``), so no GPU is needed. The page's
state is its ``window.lightest`` object (status, message, frame drawn, its lights); a picture
is the WebGL canvas itself (``preserveDrawingBuffer``), pixel for pixel the camera frame's size.
"""

from __future__ import annotations

import base64
import shutil
import time
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from collections.abc import Callable, Iterator

    from selenium.webdriver import Chrome

#: Chromium's switches: headless, WebGL on the CPU (SwiftShader), root in a container.
SWITCHES = (
    "--headless=new",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--no-sandbox",
    "--disable-dev-shm-usage",
    "--window-size=1400,1000",
)

_CAPTURE = """
const view = window.lightest;
if (!view || (arguments[0] !== null && (view.frame !== arguments[0] || !view.pictured))) {
  return null;
}
const picture = document.getElementById('view').toDataURL('image/png');
return [JSON.parse(JSON.stringify(view)), picture];
"""


class BrowserError(RuntimeError):
    """No browser to drive, or the page never got where it was waited for; one line."""


def chromium() -> tuple[str, str] | None:
    """Paths of Chromium and its chromedriver, None unless both are installed."""
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    driver = shutil.which("chromedriver")
    return (browser, driver) if browser and driver else None


class Browser:
    """One page in a headless Chromium."""

    def __init__(self, driver: Chrome) -> None:
        self.driver = driver

    def open(self, url: str) -> None:
        self.driver.get(url)

    def state(self) -> dict[str, Any]:
        """The page's ``window.lightest`` ({} before its script ran)."""
        return self.driver.execute_script("return window.lightest ?? {}") or {}

    def wait_for(
        self, done: Callable[[dict[str, Any]], bool], what: str, timeout: float = 30.0
    ) -> dict[str, Any]:
        """The page's state once ``done`` says so; BrowserError naming ``what`` and the
        page's last message after ``timeout`` seconds."""
        deadline = time.monotonic() + timeout
        while True:
            state = self.state()
            if done(state):
                return state
            if time.monotonic() > deadline:
                msg = f"the page did not get to {what} in {timeout:.0f} s: {state.get('message')!r}"
                raise BrowserError(msg)
            time.sleep(0.05)

    def capture(
        self, frame: int | None = None, timeout: float = 60.0
    ) -> tuple[dict[str, Any], bytes]:
        """The page's state and its canvas as PNG, taken together once it has drawn
        ``frame`` with its camera picture (any frame if None): the page draws the first
        lights at once, before any picture has come, and those may be of ``frame`` too."""
        deadline = time.monotonic() + timeout
        while True:
            found = self.driver.execute_script(_CAPTURE, frame)
            if found is not None:
                state, url = found
                return state, base64.b64decode(url.split(",", 1)[1])
            if time.monotonic() > deadline:
                message = self.state().get("message")
                msg = f"the page drew no frame {frame} in {timeout:.0f} s: {message!r}"
                raise BrowserError(msg)
            time.sleep(0.02)

    def errors(self) -> list[str]:
        """The page's console errors so far (scripts that threw, resources not found)."""
        return [
            entry["message"]
            for entry in self.driver.get_log("browser")
            if entry["level"] == "SEVERE" and "favicon.ico" not in entry["message"]
        ]


@contextmanager
def open_browser() -> Iterator[Browser]:
    """A headless Chromium, closed after; BrowserError if Chromium, chromedriver or selenium
    is missing (``make setup`` installs them)."""
    paths = chromium()
    if paths is None:
        msg = "chromium and chromedriver are not installed (make setup installs them)"
        raise BrowserError(msg)
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError as err:
        msg = "selenium is not installed (pip install -e '.[dev]')"
        raise BrowserError(msg) from err
    options = webdriver.ChromeOptions()
    options.binary_location = paths[0]
    for switch in SWITCHES:
        options.add_argument(switch)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(options=options, service=Service(paths[1]))
    try:
        yield Browser(driver)
    finally:
        driver.quit()
