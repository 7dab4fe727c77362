"""The app under textual-serve's driver, without the server: this test plays the server's part.

textual-serve starts ``bezsurf tui`` with ``TEXTUAL_DRIVER`` set to Textual's web driver and
speaks to it in packets on its stdin (``b"M"`` + 4-byte length + JSON: ``resize``, ``quit``)
and stdout. These tests write those packets themselves, so they need neither textual-serve
nor a browser, and pin what :mod:`tui.web_driver` and :mod:`tui.main_screen` fix: a page
closed while the app starts (``quit`` right after the page's sizes) made the app spin at
100 % CPU forever; an app whose server is gone (end of input) ran on; the page's latest size
lost to the stale first one. And the cause itself, in a small Textual app: two ``Resize``
events queued during a batch no longer answer each other for ever.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
TICK = os.sysconf("SC_CLK_TCK")


def start_app(columns: int, rows: int) -> subprocess.Popen:
    """``bezsurf tui`` as textual-serve starts it (its environment, pipes for stdin and stdout)."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
           "TEXTUAL_DRIVER": "textual.drivers.web_driver:WebDriver", "TEXTUAL_FPS": "60",
           "TEXTUAL_COLOR_SYSTEM": "truecolor", "TERM_PROGRAM": "textual", "COLUMNS": str(columns), "ROWS": str(rows)}
    return subprocess.Popen([sys.executable, "-m", "tui.cli.main", "tui", "--grid", "17"], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=env)


def send(app: subprocess.Popen, **meta) -> None:
    payload = json.dumps(meta).encode()
    app.stdin.write(b"M" + len(payload).to_bytes(4, "big") + payload)
    app.stdin.flush()


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK  # utime + stime


def collect(app: subprocess.Popen) -> bytearray:
    """Read the app's stdout on a thread (so its writes never block) into a growing buffer."""
    out = bytearray()

    def read() -> None:
        while chunk := app.stdout.read1(1 << 16):
            out.extend(chunk)

    threading.Thread(target=read, daemon=True).start()
    return out


#: CPU seconds an app may spend before a wait gives up on it: it starts and exits in ~2 s of
#: CPU (quiet or not); the hangs these tests catch spin at 100 % of a core, for ever
CPU_BUDGET = 15.0
#: and wall seconds, only so that a stuck run ends: under load 12 an app started with eleven
#: others took 27 s to exit (at 2 s of CPU), so wall time says nothing of a hang
WALL_LIMIT = 240.0


def wait_until(app: subprocess.Popen, done, what: str, cpu_budget: float = CPU_BUDGET) -> float:
    """Wait until ``done()`` (polled) and return the app's CPU seconds so far; fail, and kill
    the app, once it has spent ``cpu_budget`` seconds of CPU (or :data:`WALL_LIMIT` of wall
    time) without it. CPU, not wall time: a loaded machine only slows the app down."""
    start = time.monotonic()
    spent = 0.0
    while not done():
        try:
            spent = cpu_seconds(app.pid)
        except (FileNotFoundError, ProcessLookupError, IndexError):  # reaped meanwhile
            pass
        if spent > cpu_budget or time.monotonic() - start > WALL_LIMIT:
            app.kill()
            app.wait()
            raise AssertionError(f"{what}: not after {spent:.1f} s of the app's CPU "
                                 f"({time.monotonic() - start:.0f} s)")
        time.sleep(0.05)
    return spent


def wait_exit(app: subprocess.Popen, cpu_budget: float = CPU_BUDGET) -> float:
    """The app's CPU seconds until it exited (killed, and the test failed, if it spun)."""
    spent = wait_until(app, lambda: app.poll() is not None, "the app did not exit", cpu_budget)
    return spent


def test_a_page_closed_while_the_app_starts_ends_it():
    # what a page closed at once sends (chromium --screenshot): its size, its fitted size, quit
    app = start_app(133, 39)
    collect(app)
    send(app, type="resize", width=133, height=39)
    send(app, type="resize", width=133, height=44)
    send(app, type="quit")
    # it spun at 100 % CPU for ever (tui.main_screen); the test timed its exit at 8 s of wall
    # time, which a loaded machine took for a hang (27 s at load 12, 2 s of CPU)
    wait_exit(app)
    assert app.returncode == 0


def test_the_end_of_input_ends_the_app():
    # the server died (killed, not stopped): the app's stdin closes and nobody sends quit
    app = start_app(100, 30)
    out = collect(app)
    # the driver has started and reads its input
    wait_until(app, lambda: b"__GANGLION__" in out or app.poll() is not None, "the app did not start")
    assert app.poll() is None, "the app ended before its input did"
    app.stdin.close()
    wait_exit(app)
    assert app.returncode == 0


def footer_row(out: bytes) -> int | None:
    """The row (1-based) the footer ("q quit", the screen's last row) was last drawn on."""
    at = out.rfind(b"quit")
    moves = re.findall(rb"\x1b\[(\d+);\d+H", out[:at]) if at >= 0 else []  # cursor moves: rows;columns
    return int(moves[-1]) if moves else None


def test_the_app_takes_the_pages_latest_size():
    # the page connects at 100 x 30 (COLUMNS, ROWS), says so, and says at once it fits 100 x 40
    app = start_app(100, 30)
    out = collect(app)
    send(app, type="resize", width=100, height=30)
    send(app, type="resize", width=100, height=40)
    try:
        wait_until(app, lambda: footer_row(bytes(out)) is not None or app.poll() is not None, "the app drew no footer")
        assert app.poll() is None, "the app ended before it drew its footer"
        time.sleep(1.0)  # a later layout at the stale size would have drawn the footer again by now
        row = footer_row(bytes(out))
    finally:
        send(app, type="quit")
        wait_exit(app)
    assert row == 40  # not 30, the size the page had before it was fitted


RESIZES_IN_A_BATCH = """
import asyncio, sys
from textual import events
from textual.app import App
from textual.geometry import Size
from textual.widgets import Static
from tui.main_screen import MainScreen

class Small(App):
    def get_default_screen(self):
        return MainScreen(id="_default")

    def compose(self):
        yield Static("x")

async def main():
    app = Small()
    async with app.run_test(size=(133, 44)) as pilot:
        with app.batch_update():  # as exiting does, for good
            for height in (39, 44):  # a stale size, then the app's, not adjacent (not merged)
                app.screen.post_message(events.Resize(Size(133, height), Size(133, height)))
                app.screen.call_later(lambda: None)
            await asyncio.sleep(0.3)  # never returns while the screen's queue never empties
        await pilot.pause()
        print(tuple(app.screen.size))

asyncio.run(main())
"""


def test_resizes_queued_in_a_batch_settle_at_the_apps_size():
    # Textual's own Screen answers each Resize with one of its own: these two loop for ever,
    # starving the event loop, and the child never prints (killed at the timeout)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    child = subprocess.Popen([sys.executable, "-c", RESIZES_IN_A_BATCH], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, env=env)
    try:
        wait_until(child, lambda: child.poll() is not None, "the screen's resizes never settled")
    finally:
        stdout, stderr = child.communicate()
    assert child.returncode == 0, stderr
    assert stdout.split() == ["(133,", "44)"]
