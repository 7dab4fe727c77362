"""The plugin host: pluggy loads, blocks, checks and calls the plugins; this module records who
registered what and keeps a broken plugin from taking the others, or the program, down.

Plugins come from these places only (nothing is picked up from the current directory): the
built-ins, entry points of the group ``bezsurf.builtins`` (declared in bezsurf's
``pyproject.toml``; the engine never names the ``plugins`` package); installed distributions'
entry points of the group ``bezsurf``; the files in ``BEZSURF_PLUGINS``; ``--plugin FILE``.

pluggy loads the entry points (``load_setuptools_entrypoints``, one name at a time so one that
fails does not stop the rest), blocks what ``BEZSURF_DISABLE_PLUGINS`` names (``set_blocked``),
refuses hook implementations without a hook (``check_pending``) and calls each hook once per
plugin (``subset_hook_caller``) with a ``register`` callback bound to that plugin: the one path
of attribution (:meth:`Registry.owner`). Every registered object is stored guarded
(:func:`engine.guard.guard`). Loading is lazy (a hook runs when its kind is first needed), and
plugin code runs on a daemon thread for at most ``BEZSURF_PLUGIN_TIMEOUT`` seconds. Whatever
plugin code raises, ``SystemExit`` included, is a problem of that plugin: in
:attr:`Registry.problems`, on its :class:`PluginInfo`, and passed to ``on_problem``.
"""

from __future__ import annotations

import difflib
import hashlib
import importlib.util
import os
import re
import sys
import threading
import warnings
from dataclasses import asdict, dataclass, field
from importlib.metadata import EntryPoint, entry_points
from pathlib import Path
from types import MappingProxyType, ModuleType
from typing import Any, Callable, Iterable, Mapping, Sequence

import pluggy

from engine import hooks
from engine.guard import PluginError, describe_exception, guard, name_problem, printable, registration_problem
from engine.guard import watch_user_interrupts
from engine.types import KINDS

#: entry-point groups: the built-ins, then everyone else's
BUILTIN_GROUP = "bezsurf.builtins"
GROUP = hooks.PROJECT_NAME

#: environment variables read by :func:`configure` and :func:`default_registry`
ENV_PLUGINS = "BEZSURF_PLUGINS"
ENV_DISABLE = "BEZSURF_DISABLE_PLUGINS"
ENV_TIMEOUT = "BEZSURF_PLUGIN_TIMEOUT"

#: seconds plugin code may take to import or to run one hook
DEFAULT_TIMEOUT = 10.0

#: ``PluginInfo.origin`` of a file named with ``--plugin``: its problems make the CLI fail
ORIGIN_COMMAND_LINE = "--plugin"

#: hook name -> (registry kind, value type), from :data:`engine.types.KINDS`
HOOK_KINDS: dict[str, tuple[str, type]] = {cls.hook: (cls.kind, cls) for cls in KINDS}

__all__ = [
    "DEFAULT_TIMEOUT", "ENV_DISABLE", "ENV_PLUGINS", "ENV_TIMEOUT", "HOOK_KINDS", "PluginError",
    "PluginFile", "PluginInfo", "PluginWarning", "Registry", "build_registry", "configure",
    "default_registry", "set_default_registry",
]


class PluginWarning(UserWarning):
    """Emitted when a plugin problem is recorded instead of raised."""


@dataclass
class PluginInfo:
    """What the registry knows about one plugin, for ``bezsurf plugins``.

    ``status`` is ``"loaded"``, ``"disabled"`` (blocked by ``BEZSURF_DISABLE_PLUGINS``, never
    imported) or ``"failed"``. ``origin`` says who asked for it: ``"built-in"``,
    ``"entry point"``, ``"BEZSURF_PLUGINS"``, ``"--plugin"`` or ``"object"``
    (:meth:`Registry.register`). Every text here is safe to print (:func:`engine.guard.printable`).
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

    @property
    def requested(self) -> bool:
        """Named explicitly for this run (``--plugin``): its problems are errors, not warnings."""
        return self.origin == ORIGIN_COMMAND_LINE

    def as_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (``bezsurf plugins --json``)."""
        data = asdict(self)
        data["problems"] = data.pop("errors")
        return data


@dataclass(frozen=True)
class PluginFile:
    """A plugin file to load: its path and who named it (``--plugin`` or ``BEZSURF_PLUGINS``)."""

    path: str
    origin: str = ORIGIN_COMMAND_LINE


_in_plugin_code = threading.local()  # set on the threads that run plugin code


class _Blocker:
    """Names from ``BEZSURF_DISABLE_PLUGINS``, compared case-insensitively with ``-``, ``_``
    and ``.`` equivalent (as distribution names are); remembers which names matched."""

    def __init__(self, names: Iterable[str]):
        self._names = {self._key(n): n.strip() for n in names if n.strip()}
        self._used: set[str] = set()

    @staticmethod
    def _key(name: str) -> str:
        return re.sub(r"[-_.]+", "-", name.strip()).lower()

    def matches(self, *aliases: str | None) -> bool:
        hits = {self._key(a) for a in aliases if a} & self._names.keys()
        self._used |= hits
        return bool(hits)

    def unused(self) -> list[str]:
        return [original for key, original in self._names.items() if key not in self._used]


class Registry:
    """Everything the plugins registered, with who registered it and what went wrong.

    Parameters
    ----------
    entry_points : bool
        Load installed plugins (the entry-point group ``bezsurf``). The built-ins are always loaded.
    files : iterable of path or PluginFile
        Plugin files (a bare path counts as ``--plugin``).
    disabled : iterable of str
        Plugin names to block before they are imported.
    timeout : float, optional
        Seconds plugin code may take to import or run one hook; default ``BEZSURF_PLUGIN_TIMEOUT``
        or :data:`DEFAULT_TIMEOUT`.
    on_problem : callable, optional
        Called with each problem's sentence; default: emit a :class:`PluginWarning`.

    Examples
    --------
    >>> registry = Registry(entry_points=False)
    >>> registry.owner("functions", "franke")
    'plugins.functions'
    >>> sorted(registry.schemes)
    ['bezier', 'bezier-c1', 'clough-tocher']
    """

    def __init__(self, *, entry_points: bool = True, files: Iterable[str | os.PathLike[str] | PluginFile] = (),
                 disabled: Iterable[str] = (), timeout: float | None = None,
                 on_problem: Callable[[str], None] | None = None):
        self.on_problem = on_problem
        self._entry_points = entry_points
        self._files = [f if isinstance(f, PluginFile) else PluginFile(os.fspath(f)) for f in files]
        self._blocker = _Blocker(disabled)
        self._timeout = timeout
        self._pm = pluggy.PluginManager(hooks.PROJECT_NAME)
        self._pm.add_hookspecs(hooks)
        self._tables: dict[str, dict[str, Any]] = {cls.kind: {} for cls in KINDS}
        self._owners: dict[tuple[str, str], str] = {}
        self._infos: dict[str, PluginInfo] = {}
        self._problems: list[tuple[str | None, str]] = []  # (plugin, sentence), in order
        self._unflushed: list[str] = []
        self._loaded = False
        self._collected: set[str] = set()
        self._lock = threading.RLock()

    # -- what users read ---------------------------------------------------------------------

    def kind(self, kind: str) -> Mapping[str, Any]:
        """Read-only mapping name -> object for ``kind`` (``functions``, ``estimators``, ``schemes``)."""
        if kind not in self._tables:
            raise ValueError(f"unknown kind {kind!r}; kinds: {', '.join(self._tables)}")
        self._need(kind)
        return MappingProxyType(self._tables[kind])

    def __getattr__(self, name: str) -> Mapping[str, Any]:
        # registry.functions, .estimators, .schemes: one attribute per kind in engine.types.KINDS
        if name.startswith("_") or name not in self._tables:
            raise AttributeError(name)
        return self.kind(name)

    def get(self, kind: str, name: str) -> Any:
        """Look a name up, with an error that lists what is available."""
        table = self.kind(kind)
        if name in table:
            return table[name]
        known = ", ".join(sorted(table)) or "none"
        broken = [text for _, text in self._problems if f"{name!r}" in text]
        hint = f" ({broken[0]})" if broken else ""
        raise ValueError(printable(f"unknown {kind[:-1]} {name!r}{hint}; available: {known}"))

    def owner(self, kind: str, name: str) -> str | None:
        """The name of the plugin that registered ``name`` under ``kind``, or ``None``."""
        self._need(kind)
        return self._owners.get((kind, name))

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
        """Problems of plugins the user named on the command line (fatal for the CLI)."""
        return [text for plugin, text in self._problems if plugin in self._infos and self._infos[plugin].requested]

    def load_all(self) -> None:
        """Import every plugin and run every hook now (``bezsurf plugins``, ``--plugin``)."""
        for cls in KINDS:
            self._need(cls.kind)

    # -- adding and removing plugins (tests, plugins' own tests) ------------------------------

    def register(self, plugin: Any, name: str, *, source: str = "object") -> None:
        """Register a plugin object (a module or any object with hook implementations).

        The built-ins and installed plugins are loaded first, so they keep their names; hooks
        of kinds already in use run at once. Pair with :meth:`unregister` (in a ``finally``).

        Raises
        ------
        ValueError
            ``name`` is not a valid plugin name or is already taken.
        """
        problem = name_problem(name)
        if problem is not None:
            raise ValueError(f"plugin {problem}")
        with self._lock:
            blocked = self._blocker.matches(name)  # before loading, which reports names never matched
            self._load()
            if name in self._infos:
                raise ValueError(f"plugin name {name!r} is already taken by {self._infos[name].source}")
            info = PluginInfo(name=name, source=printable(source))
            if blocked:
                info.status = "disabled"
                self._infos[name] = info
                return
            self._register(plugin, info)
            for cls in KINDS:
                if cls.kind in self._collected:
                    self._call_hook(name, cls)
            self._flush()

    def unregister(self, name: str) -> None:
        """Remove a plugin and everything it registered (what :meth:`register` added)."""
        with self._lock:
            if self._pm.get_plugin(name) is not None:
                self._pm.unregister(name=name)
            info = self._infos.pop(name, None)
            for kind, names in (info.registered.items() if info else ()):
                for obj_name in names:
                    self._tables[kind].pop(obj_name, None)
                    self._owners.pop((kind, obj_name), None)
            self._problems = [(p, text) for p, text in self._problems if p != name]

    # -- loading -----------------------------------------------------------------------------

    def _need(self, kind: str) -> None:
        if getattr(_in_plugin_code, "active", False):
            return  # a plugin asking during loading sees what is registered so far
        with self._lock:
            self._load()
            if kind not in self._collected:
                self._collected.add(kind)
                cls = next(c for c in KINDS if c.kind == kind)
                implementers = {impl.plugin_name for impl in getattr(self._pm.hook, cls.hook).get_hookimpls()}
                for name in [n for n in self._infos if n in implementers]:
                    self._call_hook(name, cls)
            self._flush()

    def _load(self) -> None:
        if self._loaded:
            return
        self._loaded = True
        watch_user_interrupts()
        if self._timeout is None:
            self._timeout = _environment_timeout(self._note)
        builtins = _group(BUILTIN_GROUP)
        if not builtins:
            self._note(None, "no built-in plugins found (entry-point group 'bezsurf.builtins'): "
                             "install bezsurf (pip install -e .) rather than running it from a bare source tree")
        for ep in builtins:
            self._load_entry_point(ep, BUILTIN_GROUP)
        self._infos = dict(sorted(self._infos.items(), key=lambda item: self._hook_order(item[0])))
        for ep in _group(GROUP) if self._entry_points else ():
            self._load_entry_point(ep, GROUP)
        seen: set[Path] = set()
        for spec in self._files:
            self._load_file(spec, seen)
        for name in self._blocker.unused():
            known = ", ".join(sorted(self._infos)) or "none"
            self._note(None, f"{ENV_DISABLE} names {name!r}, but no plugin has that name (plugins: {known})")

    def _hook_order(self, name: str) -> int:
        """Built-ins are listed (and called) in the order of the hooks they implement."""
        implemented = {c.name for c in self._pm.get_hookcallers(self._pm.get_plugin(name)) or ()}
        return min((i for i, hook in enumerate(HOOK_KINDS) if hook in implemented), default=len(HOOK_KINDS))

    def _load_entry_point(self, ep: EntryPoint, group: str) -> None:
        builtin = group == BUILTIN_GROUP
        dist = ep.dist.name if ep.dist is not None else None
        info = PluginInfo(name=printable(ep.name), source="built-in" if builtin else printable(f"entry point {ep.value} ({dist or '?'})"),
                          version=None if builtin or ep.dist is None else printable(ep.dist.version),
                          builtin=builtin, origin="built-in" if builtin else "entry point",
                          distribution=None if builtin else dist and printable(dist))
        refusal = name_problem(ep.name)
        if refusal is None and ep.name in self._infos:
            refusal = f"name {ep.name!r} is already taken by {self._infos[ep.name].source}"
        if refusal is not None:  # listed under a name of its own
            info.name = f"{info.name} ({info.distribution})"
            self._infos[info.name] = info
            return self._fail(info, f"entry point {printable(ep.value)}: plugin {refusal}; not loaded")
        if self._blocker.matches(ep.name, dist):
            if not builtin:
                self._pm.set_blocked(ep.name)
                info.status = "disabled"
                self._infos[ep.name] = info
                return
            self._note(None, f"{ENV_DISABLE}: built-in plugin {ep.name!r} cannot be disabled")
        self._infos[ep.name] = info
        status, result = self._run(lambda: self._pm.load_setuptools_entrypoints(group, name=ep.name))
        if status == "timeout":
            self._pm.set_blocked(ep.name)  # should it finish after all, pluggy will not register it
            self._fail(info, f"loading entry point {ep.value} {result}")
        elif status == "error" and isinstance(result, (pluggy.PluginValidationError, ValueError)) \
                and self._pm.get_plugin(ep.name) is not None:
            self._pm.unregister(name=ep.name)  # pluggy keeps the hooks before the bad one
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
        name, n = stem, 1
        while name in self._infos:  # two files called plugin.py: plugin, plugin-2
            n += 1
            name = f"{stem}-{n}"
        info = PluginInfo(name=name, source=printable(str(path)), origin=spec.origin, path=printable(str(path)))
        where = "--plugin" if spec.origin == ORIGIN_COMMAND_LINE else spec.origin
        bad_name = name_problem(stem)
        if bad_name is not None:
            info.name = name = f"plugin{len(self._infos)}"
            self._infos[name] = info
            return self._fail(info, f"plugin file {shown} ({where}): its {bad_name}; rename the file")
        if self._blocker.matches(stem, spec.path, str(path)):
            self._pm.set_blocked(name)
            info.status = "disabled"
            self._infos[name] = info
            return
        self._infos[name] = info
        if not path.is_file():
            problem = "is a directory" if path.is_dir() else "does not exist"
            return self._fail(info, f"plugin file {shown} ({where}) {problem}; give the path of a .py file")
        if path.suffix != ".py":
            return self._fail(info, f"plugin file {shown} ({where}) is not a Python file (.py)")
        status, result = self._run(lambda: _import_file(path))
        if status == "timeout":
            return self._fail(info, f"importing plugin file {shown} {result}")
        if status == "error":
            return self._fail(info, f"plugin file {shown} failed to import: {describe_exception(result)}")
        version = getattr(result, "__version__", None)
        info.version = printable(version) if isinstance(version, str) else None
        self._register(result, info)

    def _register(self, plugin: Any, info: PluginInfo) -> None:
        self._infos[info.name] = info
        try:
            hash(plugin)  # pluggy's subset_hook_caller keeps plugins in a set
            self._pm.register(plugin, name=info.name)
        except TypeError:
            return self._fail(info, "cannot be registered: a plugin must be hashable (a module or a class instance)")
        except (pluggy.PluginValidationError, ValueError) as exc:  # a bad signature, registered twice
            if self._pm.get_plugin(info.name) is not None:  # pluggy keeps the hooks before the bad one
                self._pm.unregister(name=info.name)
            return self._fail(info, f"cannot be registered: {exc}")
        self._lint(info)

    def _lint(self, info: PluginInfo) -> None:
        """Mistakes that would pass silently: a hook pluggy does not know, a missing decorator."""
        plugin = self._pm.get_plugin(info.name)
        callers = self._pm.get_hookcallers(plugin) or []
        try:
            self._pm.check_pending()
        except pluggy.PluginValidationError:
            unknown = sorted(c.name for c in callers if not c.has_spec())
            for hook in unknown:
                close = difflib.get_close_matches(hook, list(HOOK_KINDS), n=1)
                hint = f" (did you mean {close[0]}?)" if close else ""
                self._note(info.name, f"{hook} is not a bezsurf hook{hint}; the plugin is not loaded")
            self._pm.unregister(name=info.name)
            info.status = "failed"
            return
        implemented = {c.name for c in callers}
        for hook in HOOK_KINDS:
            if hook not in implemented and callable(getattr(plugin, hook, None)):
                self._note(info.name, f"{hook} is not decorated with @engine.hookimpl; it is never called")
        if not implemented and not info.errors:
            self._note(info.name, "implements no bezsurf hooks (" + ", ".join(HOOK_KINDS) + ")")

    # -- calling hooks -----------------------------------------------------------------------

    def _call_hook(self, name: str, cls: type) -> None:
        info = self._infos[name]
        if cls.hook not in info.hooks:
            info.hooks.append(cls.hook)
        others = [p for n, p in self._pm.list_name_plugin() if n != name and p is not None]
        call = self._pm.subset_hook_caller(cls.hook, remove_plugins=others)
        register, close = self._register_callback(info, cls)
        status, result = self._run(lambda: call(register=register))
        close()
        if status == "timeout":
            self._note(name, f"{cls.hook} {result}")
        elif status == "error":
            self._note(name, f"{cls.hook} raised {describe_exception(result)}")
        elif result:  # pluggy collects what the implementation returned, if anything
            self._note(name, f"{cls.hook} returned {type(result[0]).__name__}; the return value is ignored: "
                             "call register(...) for each object instead")

    def _register_callback(self, info: PluginInfo, cls: type) -> tuple[Callable[[Any], None], Callable[[], None]]:
        """``register`` for one hook call of one plugin, and ``close`` to refuse later calls
        (from a hook abandoned at its time limit)."""
        gate, state = threading.Lock(), {"open": True}
        table = self._tables[cls.kind]

        def register(obj: Any) -> None:
            with gate:
                if not state["open"]:
                    return
                if not isinstance(obj, cls):
                    return self._note(info.name, f"{cls.hook} registered {type(obj).__name__}, expected engine.{cls.__name__}")
                problem = registration_problem(obj)
                if problem is not None:
                    return self._note(info.name, f"{cls.hook}: {problem}; not registered")
                if obj.name in table:
                    first = self._owners[(cls.kind, obj.name)]
                    return self._note(info.name, f"{cls.kind[:-1]} {obj.name!r} is already registered by plugin {first!r}; "
                                                 f"the second registration (by {info.name!r}) is ignored")
                table[obj.name] = guard(obj, info.name, builtin=info.builtin)
                self._owners[(cls.kind, obj.name)] = info.name
                info.registered.setdefault(cls.kind, []).append(obj.name)

        def close() -> None:
            with gate:
                state["open"] = False

        return register, close

    def _run(self, code: Callable[[], Any]) -> tuple[str, Any]:
        """Run plugin code on a daemon thread for at most the time limit:
        ``("ok", value)``, ``("error", exception)`` or ``("timeout", sentence)``.

        Anything it raises is the plugin's (a thread gets no signals, so even a
        ``KeyboardInterrupt`` there is not the user's); the user's Ctrl-C interrupts the wait.
        """
        outcome: dict[str, Any] = {}

        def target() -> None:
            _in_plugin_code.active = True
            try:
                outcome["ok"] = code()
            except BaseException as exc:  # SystemExit, KeyboardInterrupt, GeneratorExit too
                outcome["error"] = exc

        worker = threading.Thread(target=target, name="bezsurf-plugin", daemon=True)
        worker.start()
        worker.join(self._timeout)
        if worker.is_alive():
            return "timeout", (f"did not finish within {self._timeout:g} s and was abandoned "
                               f"(set {ENV_TIMEOUT} to allow longer)")
        return ("error", outcome["error"]) if "error" in outcome else ("ok", outcome.get("ok"))

    # -- problems ----------------------------------------------------------------------------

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


def _group(group: str) -> list[EntryPoint]:
    return list(entry_points(group=group))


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


# ----------------------------------------------------------------------------------------------
# the environment and the process-wide registry


def _environment(environ: Mapping[str, str] | None) -> tuple[list[PluginFile], list[str]]:
    """The files in ``BEZSURF_PLUGINS`` (``os.pathsep``-separated) and the names in
    ``BEZSURF_DISABLE_PLUGINS`` (comma-separated)."""
    env = os.environ if environ is None else environ
    files = [PluginFile(p, origin=ENV_PLUGINS) for p in env.get(ENV_PLUGINS, "").split(os.pathsep) if p.strip()]
    return files, [n.strip() for n in env.get(ENV_DISABLE, "").split(",") if n.strip()]


def _environment_timeout(note: Callable[[str | None, str], None]) -> float:
    text = os.environ.get(ENV_TIMEOUT, "").strip()
    try:
        if not text or 0 < float(text) < float("inf"):
            return float(text or DEFAULT_TIMEOUT)
    except ValueError:
        pass
    note(None, f"{ENV_TIMEOUT}={text!r} is not a positive number of seconds; using {DEFAULT_TIMEOUT:g}")
    return DEFAULT_TIMEOUT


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
    files, disabled = _environment(environ)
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
            files, disabled = _environment(None)
            _default = Registry(files=files, disabled=disabled)
        return _default


def set_default_registry(registry: Registry | None) -> None:
    """Replace (or with ``None`` reset) the process-wide registry; used by the CLI and tests."""
    global _default
    with _default_lock:
        _default = registry
