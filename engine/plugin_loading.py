"""The plugins in pluggy: how they get in (the built-ins and installed entry points, plugin files
and plugin objects, less the blocked ones), how their hooks are called, and what went wrong.

pluggy loads each entry point (``load_setuptools_entrypoints``), blocks what
``BEZSURF_DISABLE_PLUGINS`` names (``set_blocked``), refuses unknown hooks (``check_pending``)
and bad signatures, and calls the hooks (``subset_hook_caller``, one plugin at a time, each with
a ``register`` of its own: the one path of attribution). The :class:`Plugins` add what users
see: a :class:`PluginInfo` for each plugin, one sentence for each problem, and a time limit on
plugin code, which runs beside the caller (:func:`engine.background.run_beside`): whatever it
raises, ``SystemExit`` included, is that plugin's problem, not the end of the program. A plugin
*file* is imported under a private module name, without putting its directory on ``sys.path``.
"""

from __future__ import annotations

import difflib
import functools
import hashlib
import importlib.util
import itertools
import os
import re
import sys
import threading
import time
from dataclasses import asdict, dataclass, field
from importlib import metadata
from pathlib import Path
from types import ModuleType
from typing import Any, Callable, Iterable, Mapping, NamedTuple

import pluggy

from engine import hooks
from engine.background import run_beside
from engine.guard import describe_exception, is_user_interrupt, printable
from engine.plugin_output import held_output, printed_message
from engine.types import KINDS, name_problem

ENV_PLUGINS = "BEZSURF_PLUGINS"  # plugin files, separated by os.pathsep
ENV_DISABLE = "BEZSURF_DISABLE_PLUGINS"  # plugin names to block, separated by commas
ENV_TIMEOUT = "BEZSURF_PLUGIN_TIMEOUT"  # seconds plugin code may take to import or to run one hook (OwnTime)
DEFAULT_TIMEOUT = 10.0
#: the shortest wait between two looks at a plugin's own time (what a limit may be overshot by)
SHORTEST_WAIT = 0.01
BUILTIN_GROUP, GROUP = "bezsurf.builtins", hooks.PROJECT_NAME  # entry-point groups
HOOKS = [cls.hook for cls in KINDS]
PLUGIN_THREAD = "bezsurf-plugin"  # the name of the threads that run plugin code


class PluginFile(NamedTuple):
    """A plugin file to load: its path and who named it (``--plugin`` or ``BEZSURF_PLUGINS``)."""

    path: str
    origin: str = "--plugin"


def from_environment(environ: Mapping[str, str] | None = None) -> tuple[list[PluginFile], list[str]]:
    """The files in ``BEZSURF_PLUGINS`` and the names in ``BEZSURF_DISABLE_PLUGINS``.

    >>> from_environment({ENV_PLUGINS: "a.py" + os.pathsep + "b.py", ENV_DISABLE: "peaks, x"})[1]
    ['peaks', 'x']
    """
    env = os.environ if environ is None else environ
    files = [PluginFile(p, ENV_PLUGINS) for p in env.get(ENV_PLUGINS, "").split(os.pathsep) if p.strip()]
    return files, [n.strip() for n in env.get(ENV_DISABLE, "").split(",") if n.strip()]


@dataclass
class PluginInfo:
    """What the host knows about one plugin, for ``bezsurf plugins`` (every text printable).

    ``status`` is ``"loaded"``, ``"disabled"`` (blocked, never imported) or ``"failed"``;
    ``origin`` is ``"built-in"``, ``"entry point"``, ``"BEZSURF_PLUGINS"``, ``"--plugin"`` or
    ``"object"`` (:meth:`engine.registry.Registry.register`); ``hooks`` are those that ran.
    """

    name: str
    source: str
    version: str | None = None
    builtin: bool = False
    hooks: list[str] = field(default_factory=list)
    registered: dict[str, list[str]] = field(default_factory=dict)
    errors: list[str] = field(default_factory=list)
    origin: str = "object"
    status: str = "loaded"
    path: str | None = None
    distribution: str | None = None

    def as_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (``bezsurf plugins --json``)."""
        data = asdict(self)
        data["problems"] = data.pop("errors")
        return data


def _listed(name: str, limit: int = 64) -> str:
    """A refused name as ``bezsurf plugins`` lists it: each character that names may not hold
    as ``?`` and at most ``limit`` characters, so that it is safe on a terminal (nothing left
    to escape, which messages quoting it would escape twice) and a column of the table stays
    narrow (a 300-character entry-point name squeezed every other column to nothing).

    >>> _listed("c\x07tl"), _listed("a" * 80, 8)
    ('c?tl', 'aaaaa...')
    """
    name = re.sub(r"[^A-Za-z0-9_.-]", "?", str(name))
    return name if len(name) <= limit else name[:limit - 3] + "..."


def _block_key(name: str) -> str:
    """How ``BEZSURF_DISABLE_PLUGINS`` compares names: case-insensitive, with ``-``, ``_`` and
    ``.`` equivalent, as distribution names are (``Bezsurf_Peaks`` blocks ``bezsurf-peaks``)."""
    return re.sub(r"[-_.]+", "-", name.strip()).lower()


class Plugins:
    """A pluggy ``PluginManager`` with bezsurf's hooks, the plugins in it, their records and problems.

    Parameters
    ----------
    disabled : iterable of str
        Names to block (``BEZSURF_DISABLE_PLUGINS``).
    report : callable
        Called with each problem's sentence as it is found.
    """

    def __init__(self, disabled: Iterable[str], report: Callable[[str], None]):
        self.pm = pluggy.PluginManager(hooks.PROJECT_NAME)
        self.pm.add_hookspecs(hooks)
        self.report, self.timeout = report, DEFAULT_TIMEOUT
        self.infos: dict[str, PluginInfo] = {}
        self.general: list[str] = []  # the problems of no one plugin (the configuration)
        self._disabled = {_block_key(n): n.strip() for n in disabled if n.strip()}  # key -> as written
        self._used_blocks: set[str] = set()

    @property
    def problems(self) -> list[str]:
        """Every problem, one sentence each: the configuration's, then each plugin's."""
        return self.general + [f"plugin {n!r}: {text}" for n, info in self.infos.items() for text in info.errors]

    def load(self, *, entry_points: bool, files: Iterable[PluginFile]) -> None:
        """The built-ins, then installed entry points (if ``entry_points``), then ``files``."""
        self.timeout, problem = _timeout_from_environment()
        if problem:
            self.note(None, problem)
        builtins = list(metadata.entry_points(group=BUILTIN_GROUP))
        if not builtins:
            self.note(None, f"no built-in plugins found (entry-point group {BUILTIN_GROUP!r}): "
                            "install bezsurf (pip install -e .) rather than running it from a bare source tree")
        for ep in builtins:
            self._load_entry_point(ep, builtin=True)
        for ep in metadata.entry_points(group=GROUP) if entry_points else ():
            self._load_entry_point(ep, builtin=False)
        seen: set[Path] = set()
        for spec in files:
            path = Path(spec.path).expanduser().resolve()
            if path not in seen:  # named twice (say in BEZSURF_PLUGINS and --plugin): load once
                seen.add(path)
                self._load_file(spec, path)
        for key, name in self._disabled.items():
            if key not in self._used_blocks:
                self.note(None, f"{ENV_DISABLE} names {name!r}, but no plugin has that name "
                                f"(plugins: {', '.join(sorted(self.infos)) or 'none'})")

    def add_object(self, plugin: Any, name: str, source: str, *, blocked: bool) -> None:
        """Add a plugin object as ``name`` (:meth:`engine.registry.Registry.register`), unless ``blocked``.

        Raises
        ------
        ValueError
            ``name`` is already taken.
        """
        if name in self.infos:
            raise ValueError(f"plugin name {name!r} is already taken by {self.infos[name].source}")
        info = self._add(PluginInfo(name=name, source=printable(source)))
        if blocked:
            self._disable(info)
        else:
            self._register(plugin, info)

    def remove(self, name: str) -> PluginInfo | None:
        """Take plugin ``name`` out of pluggy and the records; its record, if it had one."""
        self._drop(name)
        return self.infos.pop(name, None)

    def call(self, hook: str, accept: Callable[[Any, PluginInfo], None], only: str | None = None) -> None:
        """Call ``hook`` of every plugin that implements it (or of plugin ``only``), in load order,
        one plugin at a time, each under the time limit; ``accept(obj, info)`` gets each object
        the plugin registered, after its call (pluggy's own order would let a ``tryfirst`` or
        ``trylast`` hook take a built-in's name)."""
        implementers = {impl.plugin_name for impl in getattr(self.pm.hook, hook).get_hookimpls()}
        for info in [i for n, i in self.infos.items() if n in implementers and only in (None, n)]:
            info.hooks.append(hook)
            others = self.pm.get_plugins() - {self.pm.get_plugin(info.name)}
            offered: list[Any] = []
            call = functools.partial(self.pm.subset_hook_caller(hook, remove_plugins=others), register=offered.append)
            status, result = self._run(call, info.name, limited=not info.builtin)
            for obj in offered[:]:  # a copy: a hook abandoned at its time limit may still register
                try:  # checking it runs the plugin's code too (a name whose __hash__ raises)
                    accept(obj, info)
                except BaseException as exc:
                    if is_user_interrupt(exc):
                        raise
                    self.note(info.name, f"{hook} registered an object that could not be checked "
                                         f"({describe_exception(exc)}); not registered")
            if status == "timeout":
                self.note(info.name, f"{hook} {result}")
            elif status == "error":
                self.note(info.name, f"{hook} raised {describe_exception(result)}")
            elif result:  # pluggy collects what the implementation returned, if anything
                self.note(info.name, f"{hook} returned {type(result[0]).__name__}; the return value "
                                     "is ignored: call register(...) for each object instead")

    def owner(self, kind: str, name: str) -> str | None:
        """The plugin that registered ``name`` under ``kind`` (its :attr:`PluginInfo.registered`)."""
        return next((p for p, info in self.infos.items() if name in info.registered.get(kind, ())), None)

    def blocked(self, *aliases: str | None) -> bool:
        """Whether ``BEZSURF_DISABLE_PLUGINS`` names any of ``aliases`` (and which names were used)."""
        hits = {_block_key(a) for a in aliases if a} & self._disabled.keys()
        self._used_blocks |= hits
        return bool(hits)

    def note(self, plugin: str | None, message: str) -> None:
        """Record a problem of ``plugin`` (``None``: of the configuration) as one printable sentence."""
        message = printable(message)
        if plugin is None:
            self.general.append(message)
        else:
            self.infos[plugin].errors.append(message)
        self.report(message if plugin is None else f"plugin {plugin!r}: {message}")

    # -- the steps --------------------------------------------------------------------------

    def _load_entry_point(self, ep: metadata.EntryPoint, builtin: bool) -> None:
        dist = ep.dist.name if ep.dist is not None else None
        info = PluginInfo(
            name=printable(ep.name), builtin=builtin, origin="built-in" if builtin else "entry point",
            source="built-in" if builtin else printable(f"entry point {ep.value} ({dist or '?'})"),
            version=None if builtin or ep.dist is None else printable(ep.dist.version),
            distribution=None if builtin or dist is None else printable(dist))
        refusal = name_problem(ep.name)
        if refusal is None and ep.name in self.infos:
            refusal = f"name {ep.name!r} is already taken by {self.infos[ep.name].source}"
        if refusal is not None:  # listed under a name of its own, made of name characters
            info.name = next(name for name in (f"{_listed(ep.name)} ({_listed(dist or '?')})" + f" #{k}" * (k > 1)
                                               for k in itertools.count(1)) if name not in self.infos)
            return self._fail(self._add(info), f"entry point {printable(ep.value)}: plugin {refusal}; not loaded")
        self._add(info)
        if self.blocked(ep.name, dist):
            if not builtin:
                return self._disable(info)
            self.note(None, f"{ENV_DISABLE}: built-in plugin {ep.name!r} cannot be disabled")
        group = BUILTIN_GROUP if builtin else GROUP
        status, result = self._run(functools.partial(self.pm.load_setuptools_entrypoints, group, name=ep.name), info.name,
                                   limited=not builtin)
        if status == "timeout":
            self.pm.set_blocked(ep.name)  # should it finish after all, pluggy will not register it
            self._fail(info, f"loading entry point {ep.value} {result}")
        elif status == "error":  # raised on import, or pluggy refused it (a hook with a wrong signature)
            self._drop(ep.name)  # pluggy < 1.7 keeps the hooks registered before a refused one
            why = describe_exception(result)
            if isinstance(result, pluggy.PluginValidationError):  # its lines joined, not "\x0a"-escaped
                why = f"{type(result).__name__}: {_one_line(result)}"
            self._fail(info, f"failed to load entry point {ep.value}: {why}")
        else:
            self._lint(info)

    def _load_file(self, spec: PluginFile, path: Path) -> None:
        stem, shown = path.stem, printable(spec.path)
        names = itertools.chain([stem], (f"{stem}-{k}" for k in itertools.count(2)))  # plugin, plugin-2
        info = PluginInfo(name=next(n for n in names if n not in self.infos), source=printable(str(path)),
                          origin=spec.origin, path=printable(str(path)))
        if not spec.path.strip():  # it would resolve to the current directory, named after it
            info.name = f"plugin{len(self.infos)}"
            return self._fail(self._add(info), f"plugin file '' ({spec.origin}) is an empty path; "
                              "give the path of a .py file")
        if (bad_name := name_problem(stem)) is not None:
            info.name = f"plugin{len(self.infos)}"
            return self._fail(self._add(info), f"plugin file {shown} ({spec.origin}): its {bad_name}; rename the file")
        self._add(info)
        if self.blocked(stem, spec.path, str(path)):
            return self._disable(info)
        if not path.is_file():
            what = "is a directory" if path.is_dir() else "is not a regular file" if path.exists() else "does not exist"
            return self._fail(info, f"plugin file {shown} ({spec.origin}) {what}; give the path of a .py file")
        if path.suffix != ".py":
            return self._fail(info, f"plugin file {shown} ({spec.origin}) is not a Python file (.py)")
        status, result = self._run(functools.partial(_import_file, path), info.name)
        if status == "timeout":
            return self._fail(info, f"importing plugin file {shown} {result}")
        if status == "error":
            return self._fail(info, f"plugin file {shown} failed to import: {describe_exception(result)}")
        version = getattr(result, "__version__", None)
        info.version = printable(version) if isinstance(version, str) else None
        self._register(result, info)

    def _register(self, plugin: Any, info: PluginInfo) -> None:
        """Register ``plugin`` with pluggy as ``info.name`` and check it (:meth:`_lint`)."""
        try:
            hash(plugin)  # subset_hook_caller keeps the other plugins in a set
            self.pm.register(plugin, name=info.name)
        except TypeError:
            return self._fail(info, "cannot be registered: a plugin must be hashable (a module or a class instance)")
        except (pluggy.PluginValidationError, ValueError) as exc:  # a bad signature, registered twice
            self._drop(info.name)  # pluggy < 1.7 keeps the hooks registered before a refused one
            return self._fail(info, f"cannot be registered: {_one_line(exc)}")
        self._lint(info)

    def _lint(self, info: PluginInfo) -> None:
        """Mistakes that would pass silently: a hook pluggy does not know, a missing decorator."""
        plugin = self.pm.get_plugin(info.name)
        callers = self.pm.get_hookcallers(plugin) or []
        try:
            self.pm.check_pending()
        except pluggy.PluginValidationError:
            for hook in sorted(c.name for c in callers if not c.has_spec()):
                close = difflib.get_close_matches(hook, HOOKS, n=1)
                hint = f" (did you mean {close[0]}?)" if close else ""
                self.note(info.name, f"{hook} is not a bezsurf hook{hint}; the plugin is not loaded")
            self._drop(info.name)
            info.status = "failed"
            return
        implemented = {c.name for c in callers}
        for hook in HOOKS:
            if hook not in implemented and callable(getattr(plugin, hook, None)):
                self.note(info.name, f"{hook} is not decorated with @engine.hookimpl; it is never called")
        if not implemented and not info.errors:
            self.note(info.name, "implements no bezsurf hooks (" + ", ".join(HOOKS) + ")")

    def _run(self, code: Callable[[], Any], plugin: str, limited: bool = True) -> tuple[str, Any]:
        """Run plugin code beside the caller for at most the time limit: ``("ok", value)``,
        ``("error", exception)`` or ``("timeout", sentence)``. Whatever it raises is the plugin's
        (a thread gets no signals, so not even a ``KeyboardInterrupt`` there is the user's); the
        user's Ctrl-C interrupts the wait. What it prints is held back (:func:`engine.plugin_output.held_output`) and
        reported in one warning naming ``plugin``, escaped.

        The limit is on the code's own time (:class:`OwnTime`), not on the wall clock, which
        counts the other processes of a busy machine against it.

        The built-ins (``limited=False``) are waited for as long as they take: they are bezsurf's
        own code, and every command's defaults. Abandoned at a limit (a small
        ``BEZSURF_PLUGIN_TIMEOUT``, or their imports on a machine so busy that scipy takes
        seconds to load) they left "unknown test function 'franke'; available: " and nothing to use."""
        with held_output(f"plugin {plugin!r}") as hold:
            clock = OwnTime()
            future = run_beside(functools.partial(_timed, clock, hold.run, code), name=PLUGIN_THREAD)
            try:
                error = _waited(future, clock, self.timeout) if limited else future.exception()
            except TimeoutError:
                error = TimeoutError
                hold.abandon()  # what it prints from now on is reported at the end (plugin_output.own_stdout)
        if printed := hold.take():  # a warning, not a problem: the plugin works
            self.report(printable(printed_message(hold.what, printed)))
        if error is TimeoutError:
            return "timeout", f"did not finish within {self.timeout:g} s and was abandoned (set {ENV_TIMEOUT} to allow longer)"
        return ("error", error) if error is not None else ("ok", future.result())

    def _add(self, info: PluginInfo) -> PluginInfo:
        self.infos[info.name] = info
        return info

    def _disable(self, info: PluginInfo) -> None:
        self.pm.set_blocked(info.name)
        info.status = "disabled"

    def _drop(self, name: str) -> None:
        """Unregister ``name`` from pluggy if it is there."""
        if self.pm.get_plugin(name) is not None:
            self.pm.unregister(name=name)

    def _fail(self, info: PluginInfo, message: str) -> None:
        info.status = "failed"
        self.note(info.name, message)


class OwnTime:
    """The time plugin code has taken on its thread: the wall time since it began, less the
    time the thread waited for a CPU while it could have run.

    The time limit is on this. On the wall clock alone the machine's load counted against the
    plugin: on 2 cores at load 13, the first built-in's import ran 73 ms and took 0.45 s, 0.38 s
    of it waiting for a CPU, so an import or a hook could be abandoned at a short limit only
    because other processes were running. A plugin that hangs asleep or waiting (for a lock, a
    socket, a child) waits for no CPU, so its own time is the wall time, as a spinning one's
    is its CPU time: each is abandoned at its limit as before. The wait is Linux's
    ``/proc/self/task/TID/schedstat`` (its second field: nanoseconds spent on a run queue);
    where that cannot be read, the own time is the wall time, as it was.

    >>> clock = OwnTime()
    >>> clock.begin()
    >>> 0 <= clock.seconds() < 1
    True
    """

    def __init__(self) -> None:
        # until the thread begins (Thread.start has run it already), the wall time since now
        self._began: tuple[float, int | None, str] = (time.monotonic(), None, "")

    def begin(self) -> None:
        """Start the clock; called first on the thread that runs the plugin code."""
        path = f"/proc/self/task/{threading.get_native_id()}/schedstat"
        self._began = (time.monotonic(), _run_queue_nanoseconds(path), path)  # one assignment: read whole

    def seconds(self) -> float:
        """The own time so far, in seconds (any thread may ask)."""
        started, queued, path = self._began
        wall = time.monotonic() - started
        now = _run_queue_nanoseconds(path) if queued is not None else None
        if now is None:  # no schedstat, or the thread has ended (the future is done then)
            return wall
        return max(0.0, wall - (now - queued) / 1e9)


def _run_queue_nanoseconds(path: str) -> int | None:
    """The time a thread has spent waiting for a CPU, from its ``schedstat``; ``None`` if unknown."""
    try:
        with open(path, "rb") as handle:
            return int(handle.read().split()[1])
    except (OSError, ValueError, IndexError):
        return None


def _timed(clock: OwnTime, run: Callable[[Any], Any], code: Callable[[], Any]) -> Any:
    clock.begin()
    return run(code)


def _waited(future: Any, clock: OwnTime, limit: float) -> BaseException | None:
    """``future.exception()`` once the plugin code is done; ``TimeoutError`` once it has taken
    ``limit`` seconds of its own time. Its own time grows no faster than the wall clock, so a
    wait of what is left never overshoots the limit (by more than :data:`SHORTEST_WAIT`); under
    load it is looked at again until the code is done or has used up its time."""
    while True:
        left = limit - clock.seconds()
        if left <= 0:
            raise TimeoutError
        try:
            return future.exception(timeout=max(left, SHORTEST_WAIT))
        except TimeoutError:
            continue


def _one_line(exc: BaseException) -> str:
    """pluggy's message, whose three lines (the plugin and hook, the definition, what is wrong)
    were shown as one with ``\\x0a`` between them, as lines joined by ``"; "``.

    >>> _one_line(ValueError("Plugin 'kw' for hook 'h'\\nhookimpl definition: h(register, extra)\\n"))
    "Plugin 'kw' for hook 'h'; hookimpl definition: h(register, extra)"
    """
    return "; ".join(line.strip() for line in str(exc).splitlines() if line.strip())


def _timeout_from_environment() -> tuple[float, str | None]:
    """``BEZSURF_PLUGIN_TIMEOUT`` in seconds, and the problem if it is not a positive number.

    A limit beyond ``threading.TIMEOUT_MAX`` (about 292 years; ``inf`` too) is that: a wait
    any longer overflows (``OverflowError`` from ``Future.exception``)."""
    text = os.environ.get(ENV_TIMEOUT, "").strip()
    try:
        if not text or float(text) > 0:  # NaN is not
            return min(float(text or DEFAULT_TIMEOUT), threading.TIMEOUT_MAX), None
    except ValueError:
        pass
    return DEFAULT_TIMEOUT, f"{ENV_TIMEOUT}={text!r} is not a positive number of seconds; using {DEFAULT_TIMEOUT:g}"


def _import_file(path: Path) -> ModuleType:
    """Import one file under a unique module name (its directory is *not* put on ``sys.path``).

    The module is entered in ``sys.modules`` while it runs, as a normal import would (dataclasses
    and pickling look it up there), and removed again if it fails.
    """
    digest = hashlib.sha1(str(path).encode()).hexdigest()[:10]
    module_name = f"bezsurf_plugin_{re.sub(r'[^0-9A-Za-z_]', '_', path.stem)}_{digest}"
    spec = importlib.util.spec_from_file_location(module_name, path)
    if spec is None or spec.loader is None:  # pragma: no cover - .py files always have a loader
        raise ImportError(f"cannot import {path}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[module_name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        sys.modules.pop(module_name, None)
        raise
    return module
