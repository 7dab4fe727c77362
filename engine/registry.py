"""The registry: what the plugins registered, which plugin registered it, and what went wrong.

Plugins come from these places only (nothing is picked up from the current directory): the
built-ins (entry points of the group ``bezsurf.builtins`` in bezsurf's ``pyproject.toml``; the
engine never names the ``plugins`` package), installed entry points of the group ``bezsurf``,
the files in ``BEZSURF_PLUGINS`` and ``--plugin FILE``. :mod:`engine.plugin_loading` puts them
into pluggy and calls their hooks; the registry has each hook called when its kind is first
needed and stores every object registered, guarded (:func:`engine.guard.guard`), once. Problems
are in :attr:`Registry.problems`, on each :class:`PluginInfo`, and passed to ``on_problem``
(default: a :class:`PluginWarning`) as they are found.
"""

from __future__ import annotations

import functools
import os
import threading
import warnings
from types import MappingProxyType
from typing import Any, Callable, Iterable, Mapping, Sequence

from engine.guard import PluginError, guard, printable, watch_user_interrupts
from engine.plugin_loading import (ENV_DISABLE, ENV_PLUGINS, ENV_TIMEOUT, HOOKS, PLUGIN_THREAD, PluginFile, PluginInfo,
                                   Plugins, from_environment)
from engine.types import KINDS, name_problem

__all__ = ["ENV_DISABLE", "ENV_PLUGINS", "ENV_TIMEOUT", "PluginError", "PluginFile", "PluginInfo", "PluginWarning",
           "Registry", "build_registry", "configure", "default_registry", "set_default_registry"]


class PluginWarning(UserWarning):
    """Emitted when a plugin problem is recorded instead of raised."""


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
    on_problem : callable, optional
        Called with each problem's sentence; default: emit a :class:`PluginWarning`.

    Examples
    --------
    >>> registry = Registry(entry_points=False)
    >>> registry.owner("functions", "franke"), sorted(registry.schemes)
    ('plugins.functions', ['bezier', 'bezier-c1', 'clough-tocher'])
    """

    def __init__(self, *, entry_points: bool = True, files: Iterable[str | os.PathLike[str] | PluginFile] = (),
                 disabled: Iterable[str] = (), on_problem: Callable[[str], None] | None = None):
        self.on_problem, self._entry_points = on_problem, entry_points
        self._files = [f if isinstance(f, PluginFile) else PluginFile(os.fspath(f)) for f in files]
        self._plugins = Plugins(disabled, report=self._report)
        self._tables: dict[str, dict[str, Any]] = {cls.kind: {} for cls in KINDS}
        self._collected: list[type] = []  # the kinds whose hooks have run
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
        broken = [text for text in self._plugins.problems if f"{name!r}" in text]
        hint = f" ({broken[0]})" if broken else ""
        raise ValueError(printable(f"unknown {kind[:-1]} {name!r}{hint}; available: {', '.join(sorted(table)) or 'none'}"))

    def owner(self, kind: str, name: str) -> str | None:
        """The name of the plugin that registered ``name`` under ``kind``, or ``None``."""
        self._need(kind)
        return self._plugins.owner(kind, name)

    @property
    def plugins(self) -> Mapping[str, PluginInfo]:
        """Every plugin (name -> :class:`PluginInfo`): the built-ins in the order of their kinds
        (their entry points come sorted by name), then the others in load order."""
        self.load_all()
        infos = sorted(self._plugins.infos.values(),
                       key=lambda i: (not i.builtin, HOOKS.index(i.hooks[0]) if i.builtin and i.hooks else 0))
        return MappingProxyType({info.name: info for info in infos})

    @property
    def problems(self) -> list[str]:
        """Every problem, one sentence each, naming its plugin (everything loaded first)."""
        self.load_all()
        return self._plugins.problems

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
            blocked = self._plugins.blocked(name)  # before loading, which reports the names no plugin has
            self._load()
            self._plugins.add_object(plugin, name, source, blocked=blocked)
            for cls in self._collected:
                self._plugins.call(cls.hook, functools.partial(self._accept, cls), only=name)

    def unregister(self, name: str) -> None:
        """Remove a plugin and everything it registered (what :meth:`register` added)."""
        with self._lock:
            info = self._plugins.remove(name)
            for kind, names in (info.registered.items() if info else ()):
                for obj_name in names:
                    del self._tables[kind][obj_name]

    # -- loading and calling hooks -----------------------------------------------------------

    def _need(self, kind: str) -> None:
        if threading.current_thread().name == PLUGIN_THREAD:
            return  # a plugin asking during loading sees what is registered so far
        with self._lock:
            self._load()
            cls = next(cls for cls in KINDS if cls.kind == kind)
            if cls not in self._collected:
                self._collected.append(cls)
                self._plugins.call(cls.hook, functools.partial(self._accept, cls))

    def _load(self) -> None:
        if not self._loaded:
            self._loaded = True
            watch_user_interrupts()
            self._plugins.load(entry_points=self._entry_points, files=self._files)

    def _accept(self, cls: type, obj: Any, info: PluginInfo) -> None:
        """Store what ``info``'s hook registered, guarded, if it is valid and its name is free."""
        note = functools.partial(self._plugins.note, info.name)
        if not isinstance(obj, cls):
            return note(f"{cls.hook} registered {type(obj).__name__}, expected engine.{cls.__name__}")
        if type(obj.name) is not str:  # a subclass could hash, compare and print as it likes
            return note(f"{cls.hook}: a name must be a str, not {type(obj.name).__name__}; not registered")
        if (problem := obj.registration_problem()) is not None:
            return note(f"{cls.hook}: {problem}; not registered")
        if obj.name in self._tables[cls.kind]:
            return note(f"{cls.kind[:-1]} {obj.name!r} is already registered by plugin {self._plugins.owner(cls.kind, obj.name)!r}; "
                        f"the second registration (by {info.name!r}) is ignored")
        self._tables[cls.kind][obj.name] = guard(obj, info.name, builtin=info.builtin)
        info.registered.setdefault(cls.kind, []).append(obj.name)

    def _report(self, text: str) -> None:
        """Hand a problem to ``on_problem`` (or warn) as it is found."""
        if self.on_problem is not None:
            self.on_problem(text)
        else:
            warnings.warn(text, PluginWarning, stacklevel=2)


def build_registry(plugin_objects: Iterable[tuple[str, Any, str]] = (), *, entry_points: bool = True,
                   warn: bool = True) -> Registry:
    """A private registry: the built-ins, installed entry points (with ``entry_points``) and the
    ``(name, plugin, source)`` objects; with ``warn``, problems become :class:`PluginWarning`.

    >>> build_registry(entry_points=False).owner("estimators", "cubic")
    'plugins.estimators'
    """
    registry = Registry(entry_points=entry_points, on_problem=None if warn else (lambda text: None))
    for name, plugin, source in plugin_objects:
        registry.register(plugin, name, source=source)
    return registry


# ----------------------------------------------------------------------------------------------
# the process-wide registry


def configure(paths: Sequence[str | os.PathLike[str]] = (), *, strict: bool = True,
              on_problem: Callable[[str], None] | None = None) -> Registry:
    """Install the process-wide registry for this run; the CLI calls this with ``--plugin`` paths.

    It holds the built-ins, installed entry points, the files in ``BEZSURF_PLUGINS`` and then
    ``paths``, less those blocked by ``BEZSURF_DISABLE_PLUGINS``, all loaded when first needed.
    Files named in ``paths`` are loaded at once: the user asked for them, so with ``strict`` a
    problem of one raises :class:`PluginError` (after installing the registry), whereas a
    broken installed plugin should not break commands that do not use it. The other problems
    go to ``on_problem`` (the CLI prints ``bezsurf: warning: ...``), or become :class:`PluginWarning`.
    """
    watch_user_interrupts()  # here, on the main thread: plugins may first load on a worker thread
    files, disabled = from_environment()
    files += [PluginFile(os.fspath(p)) for p in paths]
    held: list[str] = []  # with paths, the problems wait until it is known which are fatal
    registry = Registry(files=files, disabled=disabled, on_problem=held.append if paths else on_problem)
    set_default_registry(registry)
    if not paths:
        return registry
    registry.load_all()
    registry.on_problem = on_problem
    fatal = [f"plugin {info.name!r}: {text}" for info in registry.plugins.values() if info.origin == "--plugin"
             for text in info.errors] if strict else []
    for text in held:
        if text not in fatal:  # the fatal ones are in the error raised below
            registry._report(text)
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
