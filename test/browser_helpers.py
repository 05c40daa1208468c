"""A real headless Chromium driven over the Chrome DevTools protocol (CDP) with ``websockets``:
no WebDriver. Chromium comes from the system's package manager (``chromium``; scripts/test.sh
installs it when missing and it runs as root with apt). Without it the browser tests are skipped
with one line saying how to install it, except on CI (``CI=true``), where they fail instead."""
from __future__ import annotations

import base64
import contextlib
import json
import os
import shutil
import subprocess
import time
from pathlib import Path

from websockets.sync.client import connect

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or "chromium"
#: what the skip says (scripts/test.sh installs it itself where it may)
INSTALL = "install it with `sudo apt-get install chromium` (Debian/Ubuntu) to run it"
PHONE = {"width": 390, "height": 844, "deviceScaleFactor": 2, "mobile": True}


def require_chromium() -> None:
    """Skip the calling test when no chromium is installed (one line: how to install it); on
    CI (``CI=true``), which installs it as root, fail instead: CI never skips the browser."""
    import pytest
    if shutil.which(CHROMIUM):
        return
    if os.environ.get("CI", "").lower() == "true":
        pytest.fail(f"no chromium on CI (scripts/test.sh installs it as root): {CHROMIUM!r} "
                    "not found")
    pytest.skip(f"no headless browser (chromium): {INSTALL}")


class Browser:
    """One Chromium process; ``page(url)`` opens a tab."""

    def __init__(self, profile: Path):
        require_chromium()
        profile.mkdir(parents=True, exist_ok=True)
        self.proc = subprocess.Popen(
            [CHROMIUM, "--headless=new", "--no-sandbox", "--disable-gpu", "--no-first-run",
             "--disable-dev-shm-usage", "--remote-debugging-port=0",
             f"--user-data-dir={profile}", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        active = profile / "DevToolsActivePort"
        deadline = time.monotonic() + 30.0
        while not (active.exists() and len(active.read_text().splitlines()) == 2):
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"chromium did not start (exit {self.proc.poll()})")
            time.sleep(0.05)
        port, path = active.read_text().splitlines()
        self._stack = contextlib.ExitStack()
        self.ws = self._stack.enter_context(
            connect(f"ws://127.0.0.1:{port}{path}", max_size=None, open_timeout=10))
        self._id = 0

    def call(self, method: str, params: dict | None = None, session: str | None = None) -> dict:
        self._id += 1
        message = {"id": self._id, "method": method, "params": params or {}}
        if session:
            message["sessionId"] = session
        self.ws.send(json.dumps(message))
        while True:
            reply = json.loads(self.ws.recv(timeout=30))
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply["result"]

    def page(self, url: str, metrics: dict = PHONE) -> "Page":
        target = self.call("Target.createTarget", {"url": "about:blank"})["targetId"]
        session = self.call("Target.attachToTarget", {"targetId": target,
                                                      "flatten": True})["sessionId"]
        page = Page(self, session)
        page.call("Emulation.setDeviceMetricsOverride", metrics)
        page.call("Page.navigate", {"url": url})
        return page

    def close(self) -> None:
        try:
            self._stack.close()
        finally:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


class Page:
    def __init__(self, browser: Browser, session: str):
        self.browser, self.session = browser, session

    def call(self, method: str, params: dict | None = None) -> dict:
        return self.browser.call(method, params, self.session)

    def js(self, expression: str):
        """The value of a JS expression in the page (None while it throws, e.g. still loading)."""
        result = self.call("Runtime.evaluate", {"expression": expression, "returnByValue": True,
                                                "awaitPromise": True})
        if "exceptionDetails" in result:
            return None
        return result["result"].get("value")

    def text(self, element_id: str) -> str:
        return self.js(f"document.getElementById({element_id!r})?.textContent ?? ''") or ""

    def tap(self, x: float, y: float) -> None:
        """A real pointer press and release at (x, y) CSS pixels."""
        for kind in ("mousePressed", "mouseReleased"):
            self.call("Input.dispatchMouseEvent", {"type": kind, "x": x, "y": y,
                                                   "button": "left", "clickCount": 1})

    def tap_element(self, selector: str) -> None:
        box = self.js(f"(() => {{ const e = document.querySelector({selector!r}); "
                      f"e.scrollIntoView({{block: 'center'}}); const r = e.getBoundingClientRect();"
                      f" return [r.x + r.width / 2, r.y + r.height / 2]; }})()")
        self.tap(*box)

    def screenshot(self, path: Path) -> None:
        data = self.call("Page.captureScreenshot", {"format": "png"})["data"]
        path.write_bytes(base64.b64decode(data))
