"""The plugin host: pluggy loads, blocks, checks and calls the plugins; the registry records who
registered what and keeps a broken plugin from taking the others, or the program, down.

Plugins come from these places only (nothing is picked up from the current directory): the
built-ins (entry points of the group ``bezsurf.builtins`` in bezsurf's ``pyproject.toml``; the
engine never names the ``plugins`` package), installed entry points of the group ``bezsurf``,
the files in ``BEZSURF_PLUGINS`` and ``--plugin FILE`` (:mod:`engine.plugin_files`).

pluggy loads each entry point (``load_setuptools_entrypoints``), blocks what
``BEZSURF_DISABLE_PLUGINS`` names (``set_blocked``), refuses unknown hooks (``check_pending``)
and calls each plugin's hook (``subset_hook_caller``) with its own ``register`` callback: the
one path of attribution. Every registered object is stored guarded (:func:`engine.guard.guard`).
A hook runs when its kind is first needed; plugin code runs beside the caller
(:func:`engine.background.run_beside`) for at most ``BEZSURF_PLUGIN_TIMEOUT`` seconds, and
whatever it raises, ``SystemExit`` included, is that plugin's problem: in :attr:`Registry.problems`,
on its :class:`PluginInfo`, and passed to ``on_problem`` (default: a :class:`PluginWarning`).
"""

from __future__ import annotations

import difflib
import itertools
import os
import threading
import warnings
from dataclasses import asdict, dataclass, field
from importlib.metadata import EntryPoint, entry_points
from pathlib import Path
from types import MappingProxyType
from typing import Any, Callable, Iterable, Mapping, Sequence

import pluggy

from engine import hooks
from engine.background import run_beside
from engine.guard import PluginError, describe_exception, guard, name_problem, printable, registration_problem
from engine.guard import watch_user_interrupts
from engine.plugin_files import (DEFAULT_TIMEOUT, ENV_DISABLE, ENV_PLUGINS, ENV_TIMEOUT, ORIGIN_COMMAND_LINE,
                                 PluginFile, block_key, file_problem, from_environment, import_file,
                                 timeout_from_environment)
from engine.types import KINDS

BUILTIN_GROUP, GROUP = "bezsurf.builtins", hooks.PROJECT_NAME  # entry-point groups

#: hook name -> (registry kind, value type), from :data:`engine.types.KINDS`
HOOK_KINDS: dict[str, tuple[str, type]] = {cls.hook: (cls.kind, cls) for cls in KINDS}

__all__ = ["DEFAULT_TIMEOUT", "ENV_DISABLE", "ENV_PLUGINS", "ENV_TIMEOUT", "HOOK_KINDS", "PluginError",
           "PluginFile", "PluginInfo", "PluginWarning", "Registry", "build_registry", "configure",
           "default_registry", "set_default_registry"]


class PluginWarning(UserWarning):
    """Emitted when a plugin problem is recorded instead of raised."""


@dataclass
class PluginInfo:
    """What the registry knows about one plugin, for ``bezsurf plugins`` (every text printable).

    ``status`` is ``"loaded"``, ``"disabled"`` (blocked, never imported) or ``"failed"``;
    ``origin`` is ``"built-in"``, ``"entry point"``, ``"BEZSURF_PLUGINS"``, ``"--plugin"`` or
    ``"object"`` (:meth:`Registry.register`).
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


_in_plugin_code = threading.local()  # set on the threads that run plugin code


def _as_plugin_code(code: Callable[[], Any]) -> Any:
    _in_plugin_code.active = True
    return code()


class Registry:
    """Everything the plugins registered, with who registered it and what went wrong.

    Parameters
    ----------
    entry_points : bool
        Load installed plugins (the entry-point group ``bezsurf``); the built-ins always load.
    files : iterable of path or PluginFile
        Plugin files (a bare path counts as ``--plugin``).
    disabled : iterable of str
        Plugin names to block before they are imported.
    timeout : float, optional
        Seconds plugin code may take to import or run one hook (default ``BEZSURF_PLUGIN_TIMEOUT``).
    on_problem : callable, optional
        Called with each problem's sentence; default: emit a :class:`PluginWarning`.

    Examples
    --------
    >>> registry = Registry(entry_points=False)
    >>> registry.owner("functions", "franke"), sorted(registry.schemes)
    ('plugins.functions', ['bezier', 'bezier-c1', 'clough-tocher'])
    """

    def __init__(self, *, entry_points: bool = True, files: Iterable[str | os.PathLike[str] | PluginFile] = (),
                 disabled: Iterable[str] = (), timeout: float | None = None,
                 on_problem: Callable[[str], None] | None = None):
        self.on_problem, self._entry_points, self._timeout = on_problem, entry_points, timeout
        self._files = [f if isinstance(f, PluginFile) else PluginFile(os.fspath(f)) for f in files]
        self._disabled = {block_key(n): n.strip() for n in disabled if n.strip()}  # key -> as written
        self._pm = pluggy.PluginManager(hooks.PROJECT_NAME)
        self._pm.add_hookspecs(hooks)
        self._tables: dict[str, dict[str, Any]] = {cls.kind: {} for cls in KINDS}
        self._infos: dict[str, PluginInfo] = {}
        self._problems: list[tuple[str | None, str]] = []  # (plugin, sentence), in order
        self._unflushed: list[str] = []
        self._used_blocks: set[str] = set()
        self._collected: set[str] = set()  # kinds whose hooks have run
        self._loaded = False
        self._lock = threading.RLock()

    # -- what users read ---------------------------------------------------------------------

    def kind(self, kind: str) -> Mapping[str, Any]:
        """Read-only mapping name -> object for ``kind`` (``functions``, ``estimators``, ``schemes``)."""
        if kind not in self._tables:
            raise ValueError(f"unknown kind {kind!r}; kinds: {', '.join(self._tables)}")
        self._need(kind)
        return MappingProxyType(self._tables[kind])

    def __getattr__(self, name: str) -> Mapping[str, Any]:  # .functions, .estimators, .schemes
        if name.startswith("_") or name not in self._tables:
            raise AttributeError(name)
        return self.kind(name)

    def get(self, kind: str, name: str) -> Any:
        """Look a name up, with an error that lists what is available."""
        table = self.kind(kind)
        if name in table:
            return table[name]
        broken = [text for _, text in self._problems if f"{name!r}" in text]
        hint = f" ({broken[0]})" if broken else ""
        raise ValueError(printable(f"unknown {kind[:-1]} {name!r}{hint}; available: {', '.join(sorted(table)) or 'none'}"))

    def owner(self, kind: str, name: str) -> str | None:
        """The name of the plugin that registered ``name`` under ``kind``, or ``None``."""
        self._need(kind)
        return next((p for p, info in self._infos.items() if name in info.registered.get(kind, ())), None)

    @property
    def plugins(self) -> Mapping[str, PluginInfo]:
        """Every plugin (name -> :class:`PluginInfo`), built-ins first, then in load order."""
        self.load_all()
        return MappingProxyType(self._infos)

    @property
    def problems(self) -> list[str]:
        """Every problem, one sentence each, naming its plugin (everything loaded first)."""
        self.load_all()
        return [text for _, text in self._problems]

    def requested_problems(self) -> list[str]:
        """Problems of the files named with ``--plugin`` (fatal for the CLI)."""
        return [text for p, text in self._problems if p in self._infos and self._infos[p].origin == ORIGIN_COMMAND_LINE]

    def load_all(self) -> None:
        """Import every plugin and run every hook now (``bezsurf plugins``, ``--plugin``)."""
        for kind in self._tables:
            self._need(kind)

    # -- adding and removing plugins (tests, plugins' own tests) ------------------------------

    def register(self, plugin: Any, name: str, *, source: str = "object") -> None:
        """Register a plugin object (a module or any object with hook implementations).

        The built-ins and installed plugins load first, so they keep their names; hooks of kinds
        already in use run at once. Pair with :meth:`unregister` (in a ``finally``).

        Raises
        ------
        ValueError
            ``name`` is not a valid plugin name or is already taken.
        """
        if (problem := name_problem(name)) is not None:
            raise ValueError(f"plugin {problem}")
        with self._lock:
            blocked = self._blocked(name)  # before loading, which reports the names never used
            self._load()
            if name in self._infos:
                raise ValueError(f"plugin name {name!r} is already taken by {self._infos[name].source}")
            info = self._add(PluginInfo(name=name, source=printable(source)))
            if blocked:
                return self._disable(info)
            self._register(plugin, info)
            for cls in KINDS:
                if cls.kind in self._collected:
                    self._call(cls, only=name)
            self._flush()

    def unregister(self, name: str) -> None:
        """Remove a plugin and everything it registered (what :meth:`register` added)."""
        with self._lock:
            self._drop(name)
            self._pm.unblock(name)
            info = self._infos.pop(name, None)
            for kind, names in (info.registered.items() if info else ()):
                for obj_name in names:
                    self._tables[kind].pop(obj_name, None)
            self._problems = [(p, text) for p, text in self._problems if p != name]

    # -- loading -----------------------------------------------------------------------------

    def _need(self, kind: str) -> None:
        if getattr(_in_plugin_code, "active", False):
            return  # a plugin asking during loading sees what is registered so far
        with self._lock:
            self._load()
            if kind not in self._collected:
                self._collected.add(kind)
                self._call(HOOK_KINDS[next(c.hook for c in KINDS if c.kind == kind)][1])
            self._flush()

    def _load(self) -> None:
        if self._loaded:
            return
        self._loaded = True
        watch_user_interrupts()
        if self._timeout is None:
            self._timeout, problem = timeout_from_environment()
            if problem:
                self._note(None, problem)
        builtins = list(entry_points(group=BUILTIN_GROUP))
        if not builtins:
            self._note(None, f"no built-in plugins found (entry-point group {BUILTIN_GROUP!r}): "
                             "install bezsurf (pip install -e .) rather than running it from a bare source tree")
        for ep in builtins:
            self._load_entry_point(ep, builtin=True)
        # built-ins are listed (and called) in the order of their kinds, not their names
        order = {hook: i for i, hook in enumerate(HOOK_KINDS)}
        self._infos = dict(sorted(self._infos.items(), key=lambda item: min(
            (order[c.name] for c in self._pm.get_hookcallers(self._pm.get_plugin(item[0])) or () if c.name in order),
            default=len(order))))
        for ep in entry_points(group=GROUP) if self._entry_points else ():
            self._load_entry_point(ep, builtin=False)
        seen: set[Path] = set()
        for spec in self._files:
            self._load_file(spec, seen)
        for key, name in self._disabled.items():
            if key not in self._used_blocks:
                self._note(None, f"{ENV_DISABLE} names {name!r}, but no plugin has that name "
                                 f"(plugins: {', '.join(sorted(self._infos)) or 'none'})")

    def _load_entry_point(self, ep: EntryPoint, builtin: bool) -> None:
        dist = ep.dist.name if ep.dist is not None else None
        info = PluginInfo(
            name=printable(ep.name), builtin=builtin, origin="built-in" if builtin else "entry point",
            source="built-in" if builtin else printable(f"entry point {ep.value} ({dist or '?'})"),
            version=None if builtin or ep.dist is None else printable(ep.dist.version),
            distribution=None if builtin or dist is None else printable(dist))
        refusal = name_problem(ep.name)
        if refusal is None and ep.name in self._infos:
            refusal = f"name {ep.name!r} is already taken by {self._infos[ep.name].source}"
        if refusal is not None:  # listed under a name of its own
            info.name = f"{info.name} ({info.distribution})"
            return self._fail(self._add(info), f"entry point {printable(ep.value)}: plugin {refusal}; not loaded")
        self._add(info)
        if self._blocked(ep.name, dist):
            if not builtin:
                return self._disable(info)
            self._note(None, f"{ENV_DISABLE}: built-in plugin {ep.name!r} cannot be disabled")
        group = BUILTIN_GROUP if builtin else GROUP
        status, result = self._run(lambda: self._pm.load_setuptools_entrypoints(group, name=ep.name))
        if status == "timeout":
            self._pm.set_blocked(ep.name)  # should it finish after all, pluggy will not register it
            self._fail(info, f"loading entry point {ep.value} {result}")
        elif isinstance(result, (pluggy.PluginValidationError, ValueError)) and self._drop(ep.name):
            self._fail(info, f"cannot be registered: {result}")
        elif status == "error":
            self._fail(info, f"failed to load entry point {ep.value}: {describe_exception(result)}")
        else:
            self._lint(info)

    def _load_file(self, spec: PluginFile, seen: set[Path]) -> None:
        path = Path(spec.path).expanduser().resolve()
        if path in seen:  # named twice (say in BEZSURF_PLUGINS and --plugin): load once
            return
        seen.add(path)
        stem, shown = path.stem, printable(spec.path)
        name = next(n for n in itertools.chain([stem], (f"{stem}-{k}" for k in itertools.count(2))) if n not in self._infos)
        info = PluginInfo(name=name, source=printable(str(path)), origin=spec.origin, path=printable(str(path)))
        if (bad_name := name_problem(stem)) is not None:
            info.name = f"plugin{len(self._infos)}"
            return self._fail(self._add(info), f"plugin file {shown} ({spec.origin}): its {bad_name}; rename the file")
        self._add(info)
        if self._blocked(stem, spec.path, str(path)):
            return self._disable(info)
        if (problem := file_problem(path)) is not None:
            return self._fail(info, f"plugin file {shown} ({spec.origin}) {problem}")
        status, result = self._run(lambda: import_file(path))
        if status == "timeout":
            return self._fail(info, f"importing plugin file {shown} {result}")
        if status == "error":
            return self._fail(info, f"plugin file {shown} failed to import: {describe_exception(result)}")
        version = getattr(result, "__version__", None)
        info.version = printable(version) if isinstance(version, str) else None
        self._register(result, info)

    def _register(self, plugin: Any, info: PluginInfo) -> None:
        try:
            hash(plugin)  # subset_hook_caller keeps the other plugins in a set
            self._pm.register(plugin, name=info.name)
        except TypeError:
            return self._fail(info, "cannot be registered: a plugin must be hashable (a module or a class instance)")
        except (pluggy.PluginValidationError, ValueError) as exc:  # a bad signature, registered twice
            self._drop(info.name)
            return self._fail(info, f"cannot be registered: {exc}")
        self._lint(info)

    def _lint(self, info: PluginInfo) -> None:
        """Mistakes that would pass silently: a hook pluggy does not know, a missing decorator."""
        plugin = self._pm.get_plugin(info.name)
        callers = self._pm.get_hookcallers(plugin) or []
        try:
            self._pm.check_pending()
        except pluggy.PluginValidationError:
            for hook in sorted(c.name for c in callers if not c.has_spec()):
                close = difflib.get_close_matches(hook, list(HOOK_KINDS), n=1)
                hint = f" (did you mean {close[0]}?)" if close else ""
                self._note(info.name, f"{hook} is not a bezsurf hook{hint}; the plugin is not loaded")
            self._drop(info.name)
            info.status = "failed"
            return
        implemented = {c.name for c in callers}
        for hook in HOOK_KINDS:
            if hook not in implemented and callable(getattr(plugin, hook, None)):
                self._note(info.name, f"{hook} is not decorated with @engine.hookimpl; it is never called")
        if not implemented and not info.errors:
            self._note(info.name, "implements no bezsurf hooks (" + ", ".join(HOOK_KINDS) + ")")

    # -- calling hooks -----------------------------------------------------------------------

    def _call(self, cls: type, only: str | None = None) -> None:
        """Call ``cls``'s hook of every plugin that implements it (or of plugin ``only``), one
        plugin at a time, each with a ``register`` of its own."""
        implementers = {impl.plugin_name for impl in getattr(self._pm.hook, cls.hook).get_hookimpls()}
        for info in [i for n, i in self._infos.items() if n in implementers and only in (None, n)]:
            info.hooks.append(cls.hook)
            others = [p for n, p in self._pm.list_name_plugin() if n != info.name and p is not None]
            offered: list[Any] = []
            call = self._pm.subset_hook_caller(cls.hook, remove_plugins=others)
            status, result = self._run(lambda: call(register=offered.append))
            for obj in offered[:]:  # a copy: a hook abandoned at its time limit may still register
                self._accept(obj, cls, info)
            if status == "timeout":
                self._note(info.name, f"{cls.hook} {result}")
            elif status == "error":
                self._note(info.name, f"{cls.hook} raised {describe_exception(result)}")
            elif result:  # pluggy collects what the implementation returned, if anything
                self._note(info.name, f"{cls.hook} returned {type(result[0]).__name__}; the return value is "
                                      "ignored: call register(...) for each object instead")

    def _accept(self, obj: Any, cls: type, info: PluginInfo) -> None:
        """Store what ``info``'s hook registered, guarded, if it is valid and its name is free."""
        if not isinstance(obj, cls):
            return self._note(info.name, f"{cls.hook} registered {type(obj).__name__}, expected engine.{cls.__name__}")
        if (problem := registration_problem(obj)) is not None:
            return self._note(info.name, f"{cls.hook}: {problem}; not registered")
        if obj.name in self._tables[cls.kind]:
            return self._note(info.name, f"{cls.kind[:-1]} {obj.name!r} is already registered by plugin "
                                         f"{self.owner(cls.kind, obj.name)!r}; the second registration "
                                         f"(by {info.name!r}) is ignored")
        self._tables[cls.kind][obj.name] = guard(obj, info.name, builtin=info.builtin)
        info.registered.setdefault(cls.kind, []).append(obj.name)

    def _run(self, code: Callable[[], Any]) -> tuple[str, Any]:
        """Run plugin code beside the caller for at most the time limit: ``("ok", value)``,
        ``("error", exception)`` or ``("timeout", sentence)``. Whatever it raises is the plugin's
        (a thread gets no signals, so not even a ``KeyboardInterrupt`` there is the user's); the
        user's Ctrl-C interrupts the wait."""
        future = run_beside(_as_plugin_code, code, name="bezsurf-plugin")
        try:
            error = future.exception(timeout=self._timeout)
        except TimeoutError:
            return "timeout", f"did not finish within {self._timeout:g} s and was abandoned (set {ENV_TIMEOUT} to allow longer)"
        return ("error", error) if error is not None else ("ok", future.result())

    # -- bookkeeping -------------------------------------------------------------------------

    def _add(self, info: PluginInfo) -> PluginInfo:
        self._infos[info.name] = info
        return info

    def _blocked(self, *aliases: str | None) -> bool:
        hits = {block_key(a) for a in aliases if a} & self._disabled.keys()
        self._used_blocks |= hits
        return bool(hits)

    def _disable(self, info: PluginInfo) -> None:
        self._pm.set_blocked(info.name)
        info.status = "disabled"

    def _drop(self, name: str) -> bool:
        """Unregister ``name`` from pluggy if it is there (pluggy keeps the hooks before a bad one)."""
        registered = self._pm.get_plugin(name) is not None
        if registered:
            self._pm.unregister(name=name)
        return registered

    def _note(self, plugin: str | None, message: str) -> None:
        message = printable(message)
        text = f"plugin {plugin!r}: {message}" if plugin is not None else message
        self._problems.append((plugin, text))
        if plugin in self._infos:
            self._infos[plugin].errors.append(message)
        self._unflushed.append(text)

    def _fail(self, info: PluginInfo, message: str) -> None:
        info.status = "failed"
        self._note(info.name, message)

    def _flush(self) -> None:
        """Hand the new problems to ``on_problem``, on the thread that asked."""
        texts, self._unflushed = self._unflushed, []
        for text in texts:
            if self.on_problem is not None:
                self.on_problem(text)
            else:
                warnings.warn(text, PluginWarning, stacklevel=4)


# ----------------------------------------------------------------------------------------------
# the process-wide registry


def build_registry(plugin_objects: Iterable[tuple[str, Any, str]] = (), *, entry_points: bool = True,
                   files: Iterable[str | os.PathLike[str] | PluginFile] = (), disabled: Iterable[str] = (),
                   warn: bool = True) -> Registry:
    """A private registry: the built-ins, installed entry points, ``files`` and the
    ``(name, plugin, source)`` objects; with ``warn``, problems become :class:`PluginWarning`.

    >>> build_registry(entry_points=False).owner("estimators", "cubic")
    'plugins.estimators'
    """
    registry = Registry(entry_points=entry_points, files=files, disabled=disabled,
                        on_problem=None if warn else (lambda text: None))
    for name, plugin, source in plugin_objects:
        registry.register(plugin, name, source=source)
    return registry


def configure(paths: Sequence[str | os.PathLike[str]] = (), *, strict: bool = True,
              environ: Mapping[str, str] | None = None,
              on_problem: Callable[[str], None] | None = None) -> Registry:
    """Install the process-wide registry for this run; the CLI calls this with ``--plugin`` paths.

    It holds the built-ins, installed entry points, the files in ``BEZSURF_PLUGINS`` and then
    ``paths``, less those blocked by ``BEZSURF_DISABLE_PLUGINS``, all loaded when first needed.
    Files named in ``paths`` are loaded at once: the user asked for them, so with ``strict`` a
    problem of one raises :class:`PluginError` (after installing the registry), whereas a
    broken installed plugin should not break commands that do not use it. The other problems
    go to ``on_problem`` (the CLI prints ``bezsurf: warning: ...``), or become :class:`PluginWarning`.
    """
    watch_user_interrupts()
    files, disabled = from_environment(environ)
    files += [PluginFile(os.fspath(p), ORIGIN_COMMAND_LINE) for p in paths]
    registry = Registry(files=files, disabled=disabled, on_problem=(held := []).append if paths else on_problem)
    set_default_registry(registry)
    if not paths:
        return registry
    registry.load_all()
    registry.on_problem = on_problem
    fatal = registry.requested_problems() if strict else []
    for text in held:
        if text not in fatal:  # the fatal ones are in the error raised below
            warnings.warn(text, PluginWarning, stacklevel=2) if on_problem is None else on_problem(text)
    if fatal:
        raise PluginError("; ".join(fatal))
    return registry


_default: Registry | None = None
_default_lock = threading.Lock()


def default_registry() -> Registry:
    """The process-wide registry (honouring the environment variables); it loads lazily."""
    global _default
    with _default_lock:
        if _default is None:
            files, disabled = from_environment()
            _default = Registry(files=files, disabled=disabled)
        return _default


def set_default_registry(registry: Registry | None) -> None:
    """Replace (or with ``None`` reset) the process-wide registry; used by the CLI and tests."""
    global _default
    with _default_lock:
        _default = registry
