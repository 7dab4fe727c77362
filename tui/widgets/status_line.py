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


def status_text(built, show_timings: bool = True, level: int = 0) -> str:
    """One line describing a :class:`tui.render.pipeline.Build`.

    With the true function known it reports the max and RMS error on the 33 x 33 grid
    (``engine.errors``); for a data file, the residual at the sites (which should be ~0).
    ``level`` 1 and 2 are shorter forms, for narrow terminals (2 fits 80 columns).
    """
    surface = built.surface
    n, ntri = len(surface.x), len(surface.triangulation.triangles)
    seconds = format_seconds(built.seconds) if show_timings else "–"
    function = built.function_name if built.function is not None else ("file z" if level else "z from file")
    method = f"{surface.estimator} + {surface.scheme}" if level == 0 else f"{surface.estimator}+{surface.scheme}"
    err = format_error if level < 2 else _short_error
    if built.max_error is not None:
        accuracy = [f"max err {err(built.max_error)}", f"RMS {err(built.rms_error)}"]
        if level == 2:
            accuracy = [f"max {err(built.max_error)} RMS {err(built.rms_error)}"]
    else:
        accuracy = [f"residual {err(built.residual)}"]
    if level == 0:
        parts = [built.data.label, f"{n} sites", count(ntri, "triangle"), function, method, f"built in {seconds}", *accuracy]
        return " │ ".join(parts)
    counts = f"{n} sites · {ntri} tri" if level == 1 else f"{n}s/{ntri}t"
    return " · ".join([built.data.label, counts, function, method, seconds, *accuracy])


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
        if self.build is not None:
            width = self.content_size.width or 200
            for level in (0, 1, 2):
                self.text = status_text(self.build, self.show_timings, level)
                if len(self.text) <= width:
                    break
        else:
            self.text = self.message
        # one row, as wide as the screen whatever it says: no relayout
        self.update(f"{self.text}  ⟳ {self.busy}" if self.busy else self.text, layout=False)


__all__ = ["StatusLine", "format_error", "format_seconds", "status_text"]
