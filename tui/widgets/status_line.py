"""The status line under the plots: data set, sites, triangles, method, build time, errors."""

from __future__ import annotations

from typing import Any

from textual.reactive import reactive
from textual.widgets import Static

from tui.render.views import count


def format_error(value: float | None) -> str:
    """Errors in scientific notation with two significant digits (``1.2e-02``)."""
    if value is None:
        return "–"
    return f"{value:.1e}" if value == value else "nan"


def format_seconds(seconds: float | None) -> str:
    """``12 ms`` below a second, ``1.35 s`` above."""
    if seconds is None:
        return "–"
    return f"{seconds * 1000:.0f} ms" if seconds < 1 else f"{seconds:.2f} s"


def _short_error(value: float | None) -> str:
    text = format_error(value)
    return text.replace("e-0", "e-").replace("e+0", "e")


#: the forms of the status line, longest first (:func:`status_text`'s ``level``)
LEVELS = 7


def status_text(built, show_timings: bool = True, level: int = 0) -> str:
    """One line describing a :class:`tui.render.pipeline.Build`.

    With the true function known it reports the max and RMS error on the 33 x 33 grid
    (``engine.errors``); for a data file, the residual at the sites (which should be ~0).
    ``level`` 1 to 6 are ever shorter forms, for narrow terminals (2 fits 80 columns): they
    leave out, in turn, the build time, the method, the counts, the data set and the
    function, and keep the result of the build, its accuracy, to the last (at 60 columns
    the errors were cut off, at 40 all but the data set and the function).

    >>> from types import SimpleNamespace as N
    >>> surface = N(x=[0] * 36, triangulation=N(triangles=[0] * 54), estimator="auto", scheme="bezier-c1")
    >>> built = N(surface=surface, seconds=0.015, function=N(name="franke"), function_name="franke",
    ...           data=N(label="table1"), max_error=0.078, rms_error=0.017, residual=None)
    >>> for level in (2, 4, 6):
    ...     print(status_text(built, level=level))
    table1 · 36s/54t · franke · auto+bezier-c1 · 15 ms · max 7.8e-2 RMS 1.7e-2
    table1 · 36s/54t · franke · max 7.8e-2 RMS 1.7e-2
    max 7.8e-2 RMS 1.7e-2
    """
    surface = built.surface
    n, ntri = len(surface.x), len(surface.triangulation.triangles)
    seconds = format_seconds(built.seconds) if show_timings else "–"
    function = built.function_name if built.function is not None else ("file z" if level else "z from file")
    method = f"{surface.estimator} + {surface.scheme}" if level == 0 else f"{surface.estimator}+{surface.scheme}"
    err = format_error if level < 2 else _short_error
    if built.max_error is not None:
        accuracy = [f"max err {err(built.max_error)}", f"RMS {err(built.rms_error)}"]
        if level >= 2:
            accuracy = [f"max {err(built.max_error)} RMS {err(built.rms_error)}"]
    else:
        accuracy = [f"residual {err(built.residual)}"]
    if level == 0:
        parts = [built.data.label, f"{n} sites", count(ntri, "triangle"), function, method, f"built in {seconds}", *accuracy]
        return " │ ".join(parts)
    counts = f"{n} sites · {ntri} tri" if level == 1 else f"{n}s/{ntri}t"
    parts = [built.data.label, counts, function, method, seconds, *accuracy]
    # what each shorter form leaves out (level 3: the time, 4: the method, 5: the counts, 6: all
    # but the accuracy)
    drop = {3: (4,), 4: (3, 4), 5: (1, 3, 4), 6: (0, 1, 2, 3, 4)}.get(level, ())
    return " · ".join(part for k, part in enumerate(parts) if k not in drop)


class StatusLine(Static):
    """Shows the last successful build (long or short form, whichever fits), or a message, and
    what is being worked on. The app sets :attr:`build`, :attr:`message` and :attr:`busy`."""

    #: the :class:`tui.render.pipeline.Build` described (``always_update``: never compared)
    build: reactive[Any] = reactive(None, always_update=True, init=False)
    #: shown instead of a build (the engine failed to load)
    message: reactive[str] = reactive("starting…", init=False)
    #: what a worker is doing now ("" when idle)
    busy: reactive[str] = reactive("", init=False)

    def __init__(self, *, show_timings: bool = True, id: str | None = None) -> None:
        super().__init__("starting…", id=id, markup=False)
        self.show_timings = show_timings
        self.text = "starting…"

    def watch_build(self) -> None:
        self._refresh()

    def watch_message(self) -> None:
        self._refresh()

    def watch_busy(self) -> None:
        self._refresh()

    def on_resize(self) -> None:
        self._refresh()

    def _refresh(self) -> None:
        busy = f"  ⟳ {self.busy}" if self.busy else ""
        full = ""
        if self.build is not None:
            width = self.content_size.width or 200
            # the longest form that fits with what is being worked on (a narrow terminal lost
            # the errors, and "⟳ building…" behind them)
            for level in range(LEVELS):
                self.text = status_text(self.build, self.show_timings, level)
                if len(self.text) + len(busy) <= width:
                    break
            full = status_text(self.build, self.show_timings, 0)
        else:
            self.text = self.message
        # what a short form left out, under the mouse
        self.tooltip = full if full and full != self.text else None
        # one row, as wide as the screen whatever it says: no relayout
        self.update(f"{self.text}{busy}", layout=False)


__all__ = ["StatusLine", "format_error", "format_seconds", "status_text"]
