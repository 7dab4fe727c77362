"""``bezsurf serve`` in a real browser: headless Chromium loads the page, the app renders, a key
press switches a view, and screenshots are taken.

Chromium is driven over the Chrome DevTools protocol (a websocket, spoken here with aiohttp,
which textual-serve brings) rather than through Playwright or Selenium. The page draws the
terminal on a canvas, so what the app shows is read where it arrives: a script added before
the page loads hands every frame the page's websocket receives (the app's terminal output) to
the test through ``Runtime.addBinding``. Each wait is for an event (the page loaded, a frame
with the expected text), capped only so that a stuck run ends: at load 12-18 a starting app took
27 s of wall time on 2 s of CPU, so a cap of a few seconds failed a working page.

Skipped when Chromium or textual-serve is missing (CI installs Debian's ``chromium``).
"""

from __future__ import annotations

import asyncio
import base64
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("textual_serve")
aiohttp = pytest.importorskip("aiohttp")

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="needs Chromium (Debian: apt-get install chromium)")

ROOT = Path(__file__).resolve().parents[2]
WINDOW = (1400, 900)
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  f"--window-size={WINDOW[0]},{WINDOW[1]}", "--remote-debugging-port=0", "about:blank"]

#: runs in the page before its own scripts: every message the app's websocket receives goes to
#: the test as text (the terminal output is UTF-8)
RECORD_FRAMES = """
(() => {
  const Native = window.WebSocket;
  const decoder = new TextDecoder();
  window.WebSocket = function (...args) {
    const socket = new Native(...args);
    socket.addEventListener("message", async (event) => {
      let data = event.data;
      if (data instanceof Blob) data = await data.arrayBuffer();
      window.bezsurfFrame(typeof data === "string" ? data : decoder.decode(data));
    });
    return socket;
  };
  window.WebSocket.prototype = Native.prototype;
  Object.assign(window.WebSocket, Native);
})();
"""

ANSI = re.compile(r"\x1b(\[[0-?]*[ -/]*[@-~]|\][^\x07\x1b]*(\x07|\x1b\\)|[PX^_][^\x1b]*\x1b\\|.)")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for_port(port: int, process: subprocess.Popen, timeout: float = 120.0) -> None:
    """The server listens (nothing to subscribe to across processes: try to connect)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if process.poll() is not None:
            raise AssertionError(f"bezsurf serve exited: {process.stderr.read()}")
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
            return
        except OSError:
            time.sleep(0.1)
    raise AssertionError(f"bezsurf serve did not listen on port {port}")


def stop(process: subprocess.Popen) -> None:
    """End a process started here, and its children (its own session), by id."""
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGTERM)
        try:
            process.wait(5)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait(5)


class DevTools:
    """A minimal Chrome DevTools protocol client for one page."""

    def __init__(self, websocket) -> None:
        self.websocket = websocket
        self.next_id = 0
        self.replies: dict[int, asyncio.Future] = {}
        self.events: dict[str, asyncio.Queue] = {}
        self.reader = asyncio.create_task(self._read())

    async def _read(self) -> None:
        async for message in self.websocket:
            data = json.loads(message.data)
            if "id" in data:
                self.replies.pop(data["id"]).set_result(data)
            else:
                self.queue(data["method"]).put_nowait(data["params"])

    def queue(self, method: str) -> asyncio.Queue:
        return self.events.setdefault(method, asyncio.Queue())

    async def send(self, method: str, **params) -> dict:
        self.next_id += 1
        reply = self.replies[self.next_id] = asyncio.get_running_loop().create_future()
        await self.websocket.send_json({"id": self.next_id, "method": method, "params": params})
        data = await asyncio.wait_for(reply, 10)
        assert "error" not in data, data
        return data["result"]

    async def screenshot(self, path: Path) -> bytes:
        png = base64.b64decode((await self.send("Page.captureScreenshot", format="png"))["data"])
        path.write_bytes(png)
        return png

    async def press(self, key: str) -> None:
        """Type ``key`` into the terminal (xterm.js listens on its hidden text area)."""
        await self.send("Runtime.evaluate", expression="document.querySelector('.xterm-helper-textarea').focus()")
        code = f"Key{key.upper()}"
        for kind in ("keyDown", "keyUp"):
            await self.send("Input.dispatchKeyEvent", type=kind, key=key, code=code, text=key if kind == "keyDown" else "",
                            windowsVirtualKeyCode=ord(key.upper()))


class Screen:
    """The terminal text the page has received, as plain text (escape sequences removed)."""

    def __init__(self, devtools: DevTools) -> None:
        self.frames = devtools.queue("Runtime.bindingCalled")
        self.text = ""

    async def until(self, pattern: str, timeout: float = 120.0, since: int = 0) -> re.Match:
        """Wait for frames whose text (from offset ``since``) matches ``pattern``."""
        deadline = time.monotonic() + timeout
        while not (match := re.search(pattern, self.text[since:])):
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise AssertionError(f"the page never showed {pattern!r}; it showed: {self.text[since:][-2000:]!r}")
            try:
                frame = await asyncio.wait_for(self.frames.get(), remaining)
            except asyncio.TimeoutError:
                continue
            self.text += ANSI.sub("", frame["payload"])
        return match


async def drive(port: int, devtools_port: int, shots: Path) -> tuple[str, str]:
    async with aiohttp.ClientSession() as session:
        async with session.get(f"http://127.0.0.1:{devtools_port}/json/list") as reply:
            page = next(t for t in await reply.json() if t["type"] == "page")
        async with session.ws_connect(page["webSocketDebuggerUrl"], max_msg_size=0) as websocket:
            devtools = DevTools(websocket)
            screen = Screen(devtools)
            await devtools.send("Runtime.enable")  # binding calls are Runtime events
            await devtools.send("Runtime.addBinding", name="bezsurfFrame")
            await devtools.send("Page.enable")
            await devtools.send("Page.addScriptToEvaluateOnNewDocument", source=RECORD_FRAMES)
            await devtools.send("Page.navigate", url=f"http://127.0.0.1:{port}/")

            # the app renders: its control column, both axes, and the first build's status line
            await screen.until(r"Axis 2 · surf:")
            await screen.until(r"36 sites")
            for part in ("triplot", "Function", "Estimator", "contour  [c]", "q quit"):
                assert part in screen.text
            before = await devtools.screenshot(shots / "serve-surf.png")

            # a key press in the browser switches Axis 2 to contour
            mark = len(screen.text)
            await devtools.press("c")
            await screen.until(r"Axis 2 · contour", since=mark)
            after = await devtools.screenshot(shots / "serve-contour.png")
            devtools.reader.cancel()
            return before, after


@pytest.mark.slow
def test_the_app_in_a_browser_renders_and_switches_a_view_on_a_key(tmp_path):
    port = free_port()
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    server = subprocess.Popen([sys.executable, "-m", "tui.cli.main", "serve", "--host", "127.0.0.1", "--port",
                               str(port)], cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              text=True, start_new_session=True)
    profile = tmp_path / "chromium-profile"
    profile.mkdir()
    browser = None
    try:
        # the browser starts while the server does (neither needs the other until the page loads)
        browser = subprocess.Popen([CHROMIUM, *CHROMIUM_FLAGS, f"--user-data-dir={profile}"], stdout=subprocess.DEVNULL,
                                   stderr=subprocess.DEVNULL, start_new_session=True)
        wait_for_port(port, server)
        active = profile / "DevToolsActivePort"  # Chromium writes its debugging port here
        deadline = time.monotonic() + 120
        while not (active.exists() and active.read_text().strip()):
            assert time.monotonic() < deadline and browser.poll() is None, "Chromium did not start"
            time.sleep(0.05)
        devtools_port = int(active.read_text().split()[0])
        before, after = asyncio.run(asyncio.wait_for(drive(port, devtools_port, tmp_path), 300))
    finally:
        if browser is not None:
            stop(browser)
        stop(server)
    # the screenshots are PNGs of the page, and the key changed what it shows
    assert before[:8] == after[:8] == b"\x89PNG\r\n\x1a\n"
    assert before != after
    keep = os.environ.get("BEZSURF_SCREENSHOTS")  # a directory to keep the pictures in, for a person
    if keep:
        for name in ("serve-surf.png", "serve-contour.png"):
            shutil.copy(tmp_path / name, Path(keep) / name)
