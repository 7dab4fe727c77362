"""A grid of coloured character cells to text with ANSI 24-bit colour escapes.

The 3-D views (and messages) have no frame or ticks for plotext to lay out: every character
of them is decided by the renderer already (braille pixels, half-block fills, labels). For
those, building plotext's own matrix and re-colouring it cell by cell cost most of a redraw
(~300 ms of a 440 ms surf at 200x60, measured in benchmarks/bench_tui.py), so they are
written out directly: one escape per run of cells with the same colours. The output is the
same kind of text plotext writes (``ESC[38;2;r;g;bm`` foreground, ``ESC[48;2;r;g;bm``
background, ``ESC[0m`` reset), which Rich's ``Text.from_ansi`` reads back.
"""

from __future__ import annotations

import unicodedata

import numpy as np

RESET = "\x1b[0m"


class CellGrid:
    """``rows x cols`` character cells, each a character with an optional foreground and
    background colour (24-bit RGB; -1 = the terminal's default). Row 0 is the *bottom*
    (plotext's convention, and the renderer's)."""

    def __init__(self, cols: int, rows: int) -> None:
        self.cols, self.rows = int(cols), int(rows)
        self.chars = np.full((self.rows, self.cols), " ", dtype="<U1")
        # int16 holds -1..255 in a quarter of int64's memory (a picture of 2000 x 1000 cells)
        self.fg = np.full((self.rows, self.cols, 3), -1, dtype=np.int16)
        self.bg = np.full((self.rows, self.cols, 3), -1, dtype=np.int16)

    def put(self, col: int, row: int, text: str, fg=None, bg=None) -> None:
        """Write ``text`` from cell (col, row) to the right, clipped at the grid's edges (a wide
        character takes two cells, :func:`cells`; one cut in half becomes a blank)."""
        parts = list(text) if text.isascii() else cells(text)
        first, last = max(col, 0), min(col + len(parts), self.cols)
        if not 0 <= row < self.rows or first >= last:
            return
        shown = parts[first - col:last - col]
        if shown[0] == "":  # the right half of a wide character whose left half is cut off
            shown[0] = " "
        if last - col < len(parts) and parts[last - col] == "":  # its right half cut off
            shown[-1] = " "
        self.chars[row, first:last] = shown
        self.fg[row, first:last] = fg if fg is not None else -1
        self.bg[row, first:last] = bg if bg is not None else -1

    def put_many(self, cols: np.ndarray, rows: np.ndarray, chars, fg: np.ndarray, bg: np.ndarray | None = None) -> None:
        """Write one character per cell at ``(cols[k], rows[k])`` (vectorised)."""
        cols = np.asarray(cols, dtype=np.intp)
        rows = np.asarray(rows, dtype=np.intp)
        keep = (cols >= 0) & (cols < self.cols) & (rows >= 0) & (rows < self.rows)
        self.chars[rows[keep], cols[keep]] = np.asarray(chars)[keep] if np.ndim(chars) else chars
        self.fg[rows[keep], cols[keep]] = np.asarray(fg)[keep] if np.ndim(fg) > 1 else fg
        if bg is not None:
            self.bg[rows[keep], cols[keep]] = np.asarray(bg)[keep] if np.ndim(bg) > 1 else bg
        else:
            self.bg[rows[keep], cols[keep]] = -1

    def to_ansi(self, title: str | None = None, width: int | None = None) -> str:
        """The grid as lines of text, top row first, with a centred ``title`` line above it
        when given (``width`` wide, default the grid's)."""
        width = self.cols if width is None else int(width)
        lines = []
        if title is not None:
            text = fit_cells(title, width)
            used = cell_width(text)
            left = (width - used + 1) // 2
            lines.append(" " * left + text + " " * (width - left - used) + RESET)
        for row in range(self.rows - 1, -1, -1):
            lines.append(_line(self.chars[row], self.fg[row], self.bg[row]) + " " * (width - self.cols))
        return "\n".join(lines)


def cells(text: str) -> list[str]:
    """``text`` as the terminal cells it takes, one string each: a wide character (CJK, most
    emoji) is itself then ``""`` (the cell it covers), a zero-width one (a combining accent
    left after NFC, a joiner) is left out, so that a row of cells is as wide as the grid.

    >>> cells("a数b")
    ['a', '数', '', 'b']
    >>> cells("e\u0301t\u00e9")  # decomposed é (as macOS writes file names) composes
    ['é', 't', 'é']
    """
    from rich.cells import get_character_cell_size

    out: list[str] = []
    for ch in unicodedata.normalize("NFC", text):
        width = get_character_cell_size(ch)
        if width == 2:
            out += [ch, ""]
        elif width == 1:
            out.append(ch)
    return out


def cell_width(text: str) -> int:
    """How many terminal cells ``text`` takes (:func:`cells`)."""
    return len(text) if text.isascii() else len(cells(text))


def fit_cells(text: str, width: int) -> str:
    """``text`` cut to ``width`` cells, with an ellipsis when cut.

    >>> fit_cells("surf: 数据.csv", 10)
    'surf: 数…'
    """
    if cell_width(text) <= width:
        return text
    kept = cells(text)[: max(width - 1, 0)]
    if kept and kept[-1] != "" and cell_width(kept[-1]) == 2:  # half a wide character
        kept[-1] = ""
    return "".join(kept) + "…"


def _line(chars: np.ndarray, fg: np.ndarray, bg: np.ndarray) -> str:
    # a new run wherever either colour changes; the runs' colours read as Python ints once
    # (formatting numpy scalars one by one was a quarter of a 3-D redraw)
    key = np.concatenate([fg, bg], axis=1)
    change = np.ones(len(chars), dtype=bool)
    change[1:] = np.any(key[1:] != key[:-1], axis=1)
    starts = np.flatnonzero(change)
    bounds = starts.tolist() + [len(chars)]
    chars = chars.tolist()  # one string a cell: "" for the cell a wide character covers
    parts = []
    for a, b, (fr, fg_, fb, br, bg_, bb) in zip(bounds[:-1], bounds[1:], key[starts].tolist()):
        text = "".join(chars[a:b])
        if fr < 0 and br < 0:
            parts.append(text)
            continue
        escape = f"\x1b[48;2;{br};{bg_};{bb}m" if br >= 0 else ""
        if fr >= 0:
            escape += f"\x1b[38;2;{fr};{fg_};{fb}m"
        parts.append(escape + text + RESET)
    return "".join(parts)
