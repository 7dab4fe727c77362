"""``bezsurf serve`` leaves no app process behind: not when a page closes, not when it stops.

Each page the server serves runs its own app process, a child of the server. A page is opened
by headless Chromium (``--screenshot``: it loads the page and exits at once, which closes the
websocket while the app is still starting, the case that used to spin at 100 % CPU for ever)
or by a websocket client speaking the page's protocol (when only the server's shutdown is
under test). Children are found in /proc by their parent's id.

Skipped without textual-serve (and without Chromium for the browser test), or without /proc.
"""

from __future__ import annotations

import asyncio
import os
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
pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads processes from /proc")

from test_serve import free_port  # noqa: E402 (after the skips: test_serve needs textual-serve too)

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
ROOT = Path(__file__).resolve().parents[2]
TICK = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100


def stat(pid: int) -> list[str] | None:
    """The fields of /proc/PID/stat after the command name (None: no such process)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None


def alive(pid: int) -> bool:
    fields = stat(pid)
    return fields is not None and fields[0] != "Z"  # a zombie has exited (its parent has not reaped it)


def children(pid: int) -> list[int]:
    found = []
    for entry in Path("/proc").glob("[0-9]*"):
        fields = stat(int(entry.name))
        if fields is not None and int(fields[1]) == pid:
            found.append(int(entry.name))
    return found


def cpu_seconds(pid: int) -> float | None:
    fields = stat(pid)
    return None if fields is None else (int(fields[11]) + int(fields[12])) / TICK


#: wall seconds a wait gives up after: only to end a stuck run (at load 12-18 an app took 27 s to
#: start and exit on 2 s of CPU); what the tests check is that things end, or their CPU time
WALL_LIMIT = 120.0


def start_server(tmp_path: Path) -> tuple[subprocess.Popen, int]:
    port = free_port()
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    server = subprocess.Popen([sys.executable, "-m", "tui.cli.main", "serve", "--port", str(port)], cwd=tmp_path,
                              env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.monotonic() + WALL_LIMIT
    while True:
        assert server.poll() is None, "bezsurf serve exited"
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
            return server, port
        except OSError:
            assert time.monotonic() < deadline, "bezsurf serve did not listen"
            time.sleep(0.05)


def end(server: subprocess.Popen, pids: list[int]) -> None:
    """Kill whatever a test leaves (the server's session, the apps it saw), by id."""
    if server.poll() is None:
        os.killpg(server.pid, signal.SIGKILL)
        server.wait(5)
    for pid in pids:
        if alive(pid):
            os.kill(pid, signal.SIGKILL)


def wait_gone(pids: list[int], timeout: float) -> list[int]:
    """Wait for these processes to exit; returns those still running after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while (running := [pid for pid in pids if alive(pid)]) and time.monotonic() < deadline:
        time.sleep(0.05)
    return running


@pytest.mark.slow
@pytest.mark.skipif(CHROMIUM is None, reason="needs Chromium (Debian: apt-get install chromium)")
def test_a_closed_page_ends_its_app(tmp_path):
    server, port = start_server(tmp_path)
    apps: list[int] = []
    try:
        # Chromium opens the page, the server starts its app, Chromium exits: the page is closed
        browser = subprocess.Popen([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
                                    f"--user-data-dir={tmp_path / 'profile'}", f"--screenshot={tmp_path / 's.png'}",
                                    "--window-size=1200,800", "--virtual-time-budget=3000",
                                    f"http://127.0.0.1:{port}/"],
                                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        try:
            while browser.poll() is None:  # note every app the page starts (it may end quickly)
                apps += [pid for pid in children(server.pid) if pid not in apps]
                time.sleep(0.02)
        finally:
            if browser.poll() is None:
                os.killpg(browser.pid, signal.SIGKILL)
            browser.wait(10)
        apps += [pid for pid in children(server.pid) if pid not in apps]
        assert apps, "the page started no app"
        # it ends, without spinning first (it used to run at 100 % CPU for ever, ignoring SIGTERM)
        at_close = {pid: cpu_seconds(pid) for pid in apps}
        last = dict(at_close)
        closed = time.monotonic()

        def spent() -> dict[int, float]:
            return {pid: last[pid] - at_close[pid] for pid in apps if at_close[pid] is not None}

        # bounded by the apps' CPU, not wall time: a loaded machine only slows them down
        while ((running := [pid for pid in apps if alive(pid)]) and time.monotonic() - closed < WALL_LIMIT
               and all(seconds < 3 for seconds in spent().values())):
            last.update({pid: t for pid in running if (t := cpu_seconds(pid)) is not None})
            time.sleep(0.05)
        after = spent()
        assert not running, f"apps still running after the page closed, CPU seconds since: {after}"
        assert all(seconds < 3 for seconds in after.values()), f"CPU seconds after the page closed: {after}"
        assert server.poll() is None  # and the server serves on
    finally:
        end(server, apps)


async def open_page(port: int) -> tuple[aiohttp.ClientSession, aiohttp.ClientWebSocketResponse]:
    """A websocket client in the page's place: says its size, then reads what the app sends."""
    session = aiohttp.ClientSession()
    websocket = await session.ws_connect(f"http://127.0.0.1:{port}/ws?width=100&height=30")
    await websocket.send_json(["resize", {"width": 100, "height": 30}])
    return session, websocket


async def drain(websocket: aiohttp.ClientWebSocketResponse) -> None:
    async for _ in websocket:  # answers the server's close, too
        pass


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT, signal.SIGKILL], ids=lambda s: s.name)
def test_stopping_the_server_ends_the_apps(sig, tmp_path):
    server, port = start_server(tmp_path)
    apps: list[int] = []

    async def scenario() -> float:
        session, websocket = await open_page(port)
        try:
            # the app runs once it writes to the page (the server relays its output)
            message = await websocket.receive(timeout=WALL_LIMIT)
            assert message.type == aiohttp.WSMsgType.BINARY, message
            apps.extend(children(server.pid))
            assert apps, "the page started no app"
            reader = asyncio.create_task(drain(websocket))  # keep reading and answering, as a page does
            stopped = time.monotonic()
            os.kill(server.pid, sig)  # the server alone, as `kill` or Ctrl+C in its terminal (its group) would
            while server.poll() is None and time.monotonic() - stopped < WALL_LIMIT:
                await asyncio.sleep(0.05)
            reader.cancel()
            return time.monotonic() - stopped
        finally:
            await websocket.close()
            await session.close()

    try:
        took = asyncio.run(scenario())
        assert server.poll() is not None, f"the server still ran {took:.1f} s after {sig.name}"
        running = wait_gone(apps, WALL_LIMIT)
        assert not running, f"app processes {running} outlived the server ({sig.name})"
    finally:
        end(server, apps)
