"""Terminal app timings: redraw per view, and time to the first frame.

Run by hand (takes about a minute)::

    python benchmarks/bench_tui.py            # table1 and halton:10000, pane and full size
    python benchmarks/bench_tui.py --quick    # fewer repeats
    python benchmarks/bench_tui.py --views    # fill ratios and redraws only (no app start-up)

Targets (issues 3 and 11): every view of table1 redraws in under 100 ms at 200x60, under 1 s
for 10 000 sites, with surf lit; the app shows its first frame within 1.5 s of launch. At
MATLAB's view surf, mesh and trimesh fill >= 85 % of the plot area in the binding direction
and >= 60 % in the other, at 80x24, 140x44 and 240x70.

*Fill* is the bounding box of what a 3-D view draws (the surface and the plot box: floor, z
axis, back walls; labels and colour bar not counted), read off the rendered text, over the
data area (the canvas less the colour bar), as ``tests/tui/test_layout.py`` checks it;
*surface only* is the same for the surface's own projected vertices.

*Redraw* is what a rotation costs: drawing a built scene (``render_scene``) at a new camera
angle each time (a zoom or theme change costs the same; a resize also builds the grid for
the new size once). Both wall and CPU time are reported: on a shared machine the wall time
is mostly waiting for a core. *Rebuild* adds building the scene (grid evaluation, contour tracing) from
a reconstructed surface, what choosing another view costs. Both are timed at the size of one
plot pane of a 200x60 terminal (what the app draws) and at the full 200x60 (the worst case,
``bezsurf plot --size 200x60``). The reconstruction itself is reported apart.
"""

from __future__ import annotations

import argparse
import os
import pty
import select
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

VIEWS = ("triplot", "trimesh", "mesh", "surf", "contour")
#: content size of one plot pane when the app runs in a 200x60 terminal (measured with the pilot)
PANE_200x60 = (85, 56)


def best_of(fn, repeats: int) -> tuple[float, float, float]:
    """Best and median wall seconds of ``repeats`` calls, and the best CPU seconds (this
    process's, ``time.process_time``): on a shared machine the wall time is mostly waiting
    for a core, the CPU time is what the code costs (an idle machine's wall time)."""
    times, cpu = [], []
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        fn()
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return min(times), statistics.median(times), min(cpu)


def bench_views(spec: str, repeats: int) -> list[tuple]:
    from tui.render.camera import Camera
    from tui.render.draw import _plotext_frame, render_scene
    from tui.render.pipeline import build, load_data, scene_for

    build(load_data("table1"), "franke")  # imports and first-call costs, not timed
    t = time.perf_counter()
    built = build(load_data(spec), "franke")
    rebuild_s = time.perf_counter() - t
    rows = [(spec, "reconstruct + errors", "", rebuild_s * 1000, rebuild_s * 1000, float("nan"))]
    for view in VIEWS:
        scene = scene_for(view, built)
        render_scene(scene, *PANE_200x60)  # warm up
        for label, size in (("pane 85x56", PANE_200x60), ("full 200x60", (200, 60))):
            render_scene(scene, *size)  # the grid that suits this size (built once per size)
            # a rotation: each redraw at another camera, as the arrow keys give
            cameras = iter([Camera().rotated(15 * k, 5) for k in range(1, repeats + 1)])
            lo, med, cpu = best_of(lambda: render_scene(scene, *size, camera=next(cameras)), repeats)
            rows.append((spec, f"redraw {view}", label, lo * 1000, med * 1000, cpu * 1000))
        camera = Camera().rotated(15, 5)
        if scene.dims == 2:  # plotext's frame is cached per size: what a first draw at a size costs
            def uncached():
                _plotext_frame.cache_clear()
                render_scene(scene, 200, 60, camera=camera)

            lo, med, cpu = best_of(uncached, repeats)
            rows.append((spec, f"redraw {view}, new frame", "full 200x60", lo * 1000, med * 1000, cpu * 1000))
        lo, med, cpu = best_of(lambda: render_scene(scene_for(view, built), *PANE_200x60, camera=camera), repeats)
        rows.append((spec, f"rebuild {view}", "pane 85x56", lo * 1000, med * 1000, cpu * 1000))
    return rows


def drawn_fraction(picture) -> tuple[float, float]:
    """Width and height of the bounding box of a picture's graphic cells (braille dots, half
    and full blocks; not labels) in its data area, read off the rendered text, as fractions
    of the data area."""
    import re

    from tui.render.draw import to_plain

    graphic = re.compile("[\u2801-\u28ff\u2580-\u259f]")
    cols = picture.layout.data_cols
    hits = [(row, m.start()) for row, line in enumerate(to_plain(picture.ansi()).split("\n"))
            for m in graphic.finditer(line[:cols])]
    rows, columns = [r for r, _ in hits], [c for _, c in hits]
    return ((max(columns) - min(columns) + 1) / cols,
            (max(rows) - min(rows) + 1) / picture.layout.canvas_rows)


def fill_ratios() -> list[tuple]:
    """(view, size, scene width, scene height, surface width, surface height) fractions."""
    import numpy as np

    from tui.render.draw import PX, PY, draw_scene
    from tui.render.pipeline import build, load_data, scene_for

    built = build(load_data("table1"), "franke")
    rows = []
    for view in ("surf", "mesh", "trimesh"):
        scene = scene_for(view, built)
        for size in ((80, 24), (140, 44), (240, 70)):
            picture = draw_scene(scene, *size)
            layout = picture.layout
            drawn = picture.scene
            points = drawn.faces.triangles.reshape(-1, 3)
            p = picture.projection(points[np.isfinite(points).all(axis=1)])
            cols, lines = np.floor(p[:, 0] / PX), np.floor(p[:, 1] / PY)
            rows.append((view, f"{size[0]}x{size[1]}", *drawn_fraction(picture),
                         (cols.max() - cols.min() + 1) / layout.data_cols,
                         (lines.max() - lines.min() + 1) / layout.canvas_rows))
    return rows


def first_frame(repeats: int) -> list[tuple[float, float]]:
    """Seconds from spawning ``bezsurf`` in a 200x60 pseudo-terminal to its first frame (the
    control column painted) and to the status line of the first surface."""
    results = []
    for _ in range(repeats):
        pid, fd = pty.fork()
        if pid == 0:  # child: the app, as a user starts it
            os.environ.update({"TERM": "xterm-256color", "COLUMNS": "200", "LINES": "60", "COLORTERM": "truecolor"})
            os.chdir(ROOT)
            os.execvp(sys.executable, [sys.executable, "-m", "tui.cli.main"])
        import fcntl
        import struct
        import termios

        fcntl.ioctl(fd, termios.TIOCSWINSZ, struct.pack("HHHH", 60, 200, 0, 0))
        started = time.perf_counter()
        seen = b""
        frame = status = None
        while time.perf_counter() - started < 20 and status is None:
            ready, _, _ = select.select([fd], [], [], 0.05)
            if ready:
                try:
                    seen += os.read(fd, 65536)
                except OSError:
                    break
            if frame is None and b"Axis" in seen and b"Function" in seen:
                frame = time.perf_counter() - started
            if frame is not None and b"sites" in seen and b"triangles" in seen:
                status = time.perf_counter() - started
        os.write(fd, b"q")
        _reap(pid, fd)
        results.append((frame or float("nan"), status or float("nan")))
    return results


def _reap(pid: int, fd: int, timeout: float = 10.0) -> None:
    """Wait for the child to quit, reading its output meanwhile (a full pty would block it)."""
    started = time.perf_counter()
    while time.perf_counter() - started < timeout:
        ready, _, _ = select.select([fd], [], [], 0.05)
        if ready:
            try:
                os.read(fd, 65536)
            except OSError:  # the child closed the terminal: it has exited
                break
        if os.waitpid(pid, os.WNOHANG)[0]:
            break
    else:
        os.kill(pid, 9)
    try:
        os.waitpid(pid, 0)
    except ChildProcessError:
        pass
    os.close(fd)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    parser.add_argument("--views", action="store_true", help="fill ratios and redraws only")
    args = parser.parse_args()
    repeats = 3 if args.quick else 7
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}; "
          f"best and median of {repeats} runs\n")
    print("fill at MATLAB's view (az -37.5, el 30), table1 franke: width x height of the data area")
    print(f"{'view':8} {'size':8} {'scene':>13} {'surface only':>14}")
    for view, size, sw, sh, cw, ch in fill_ratios():
        print(f"{view:8} {size:8} {sw:6.2f} x {sh:4.2f} {cw:7.2f} x {ch:4.2f}")
    print()
    print(f"{'data':14} {'step':24} {'size':12} {'best ms':>9} {'median ms':>10} {'best CPU ms':>12}")
    for spec in ("table1", "halton:10000"):
        for row in bench_views(spec, repeats):
            print(f"{row[0]:14} {row[1]:24} {row[2]:12} {row[3]:9.1f} {row[4]:10.1f} {row[5]:12.1f}")
        print()
    print(f"load average at the end {os.getloadavg()[0]:.1f}")
    if args.views:
        return 0
    frames = first_frame(3 if args.quick else 5)
    print("time to first frame (control column and axes painted), 200x60 pty:")
    print("  " + ", ".join(f"{f:.2f} s" for f, _ in frames) + f"   best {min(f for f, _ in frames):.2f} s")
    print("time to the first surface's status line:")
    print("  " + ", ".join(f"{s:.2f} s" for _, s in frames) + f"   best {min(s for _, s in frames):.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
