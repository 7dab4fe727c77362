"""The plugin host: collects test functions, estimators and schemes from every plugin.

Plugins come from these places, and only these (plugins run code, so nothing is ever picked
up from the current directory implicitly):

1. the built-ins in the ``plugins`` package, registered through the same hooks as anyone's;
2. installed distributions exposing the entry-point group ``bezsurf``;
3. files listed in the ``BEZSURF_PLUGINS`` environment variable (``os.pathsep``-separated);
4. files named on the command line, ``bezsurf --plugin FILE`` (see :func:`configure`).

``BEZSURF_DISABLE_PLUGINS=name,...`` blocks plugins by name *before* they are imported: an
entry point by its name or its distribution's name, a file by its stem (``my_plugin`` for
``my_plugin.py``) or its path. Built-ins cannot be blocked (every command's defaults come from
them); naming one is reported as a problem.

Each hook implementation is called on its own with a ``register`` callback bound to its plugin,
so the registry knows who registered what (:meth:`Registry.owner`), a name registered twice is
refused naming both plugins, and a plugin that fails to import, raises in a hook or registers
something invalid does not take the others down: its problem is recorded in
:attr:`Registry.problems` (and on its :class:`PluginInfo`) and emitted as a
:class:`PluginWarning`. Objects registered by external plugins are stored wrapped by
:func:`engine.plugin_checks.guard`, so what they return is checked on every call.
"""

from __future__ import annotations

import difflib
import hashlib
import importlib
import importlib.util
import os
import re
import sys
import threading
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path
from types import MappingProxyType, ModuleType
from typing import Any, Callable, Iterable, Mapping, Sequence

import pluggy

from engine import hooks, plugin_checks
from engine.plugin_checks import PluginError
from engine.types import DerivativeEstimator, PatchScheme, TestFunction

#: hook name -> (registry kind, value type it must register)
HOOK_KINDS: dict[str, tuple[str, type]] = {
    "bezsurf_test_functions": ("functions", TestFunction),
    "bezsurf_derivative_estimators": ("estimators", DerivativeEstimator),
    "bezsurf_patch_schemes": ("schemes", PatchScheme),
}

BUILTIN_MODULES = ("plugins.functions", "plugins.estimators", "plugins.schemes")

#: environment variables read by :func:`configure` and :func:`default_registry`
ENV_PLUGINS = "BEZSURF_PLUGINS"
ENV_DISABLE = "BEZSURF_DISABLE_PLUGINS"

#: ``PluginInfo.origin`` of a file named with ``--plugin``: its problems make the CLI fail
ORIGIN_COMMAND_LINE = "--plugin"

__all__ = [
    "BUILTIN_MODULES",
    "ENV_DISABLE",
    "ENV_PLUGINS",
    "HOOK_KINDS",
    "PluginError",
    "PluginFile",
    "PluginInfo",
    "PluginWarning",
    "Registry",
    "build_registry",
    "collect",
    "configure",
    "default_registry",
    "new_plugin_manager",
    "set_default_registry",
]


class PluginWarning(UserWarning):
    """Emitted when a plugin problem is recorded instead of raised."""


@dataclass
class PluginInfo:
    """What the registry knows about one plugin, for ``bezsurf plugins``.

    ``status`` is ``"loaded"``, ``"disabled"`` (blocked by ``BEZSURF_DISABLE_PLUGINS``, never
    imported) or ``"failed"`` (could not be imported or registered). ``origin`` says who asked
    for it: ``"built-in"``, ``"entry point"``, ``"BEZSURF_PLUGINS"``, ``"--plugin"`` or
    ``"object"`` (passed to :func:`build_registry` directly).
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


@dataclass
class Registry:
    """Everything the plugins registered, with who registered it and what went wrong."""

    functions: dict[str, TestFunction] = field(default_factory=dict)
    estimators: dict[str, DerivativeEstimator] = field(default_factory=dict)
    schemes: dict[str, PatchScheme] = field(default_factory=dict)
    owners: dict[tuple[str, str], str] = field(default_factory=dict)
    plugins: dict[str, PluginInfo] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)

    def kind(self, kind: str) -> Mapping[str, Any]:
        """Read-only mapping name -> object for ``kind`` in functions/estimators/schemes."""
        return MappingProxyType(getattr(self, kind))

    def get(self, kind: str, name: str) -> Any:
        """Look a name up, with an error that lists what is available."""
        table = getattr(self, kind)
        try:
            return table[name]
        except KeyError:
            singular = kind[:-1]
            known = ", ".join(sorted(table)) or "none"
            broken = [p for p in self.problems if f"{name!r}" in p]
            hint = f" ({broken[0]})" if broken else ""
            raise ValueError(f"unknown {singular} {name!r}{hint}; available: {known}") from None

    def owner(self, kind: str, name: str) -> str | None:
        """The name of the plugin that registered ``name`` under ``kind``, or ``None``.

        >>> registry = Registry()
        >>> registry.owner("estimators", "lsq") is None
        True
        """
        return self.owners.get((kind, name))

    def requested_problems(self) -> list[str]:
        """Problems of plugins the user named on the command line (fatal for the CLI)."""
        return [
            f"plugin {info.name!r}: {error}" if info.source in error else f"plugin {info.name!r} ({info.source}): {error}"
            for info in self.plugins.values() if info.requested for error in info.errors
        ]

    def record_problem(self, plugin: str, message: str) -> None:
        """Record (and warn about) a problem of ``plugin``."""
        text = self._note(plugin, message)
        warnings.warn(text, PluginWarning, stacklevel=3)

    def _note(self, plugin: str | None, message: str) -> str:
        text = f"plugin {plugin!r}: {message}" if plugin is not None else message
        self.problems.append(text)
        if plugin in self.plugins:
            self.plugins[plugin].errors.append(message)
        return text


# ----------------------------------------------------------------------------------------------
# calling hooks


def _register_callback(registry: Registry, plugin: str, hook: str) -> Callable[[Any], None]:
    kind, value_type = HOOK_KINDS[hook]
    info = registry.plugins[plugin]

    def register(obj: Any) -> None:
        if not isinstance(obj, value_type):
            registry._note(
                plugin, f"{hook} registered {type(obj).__name__}, expected engine.{value_type.__name__}"
            )
            return
        invalid = plugin_checks.check_registration(obj)
        if invalid is not None:
            registry._note(plugin, f"{hook}: {invalid}; not registered")
            return
        name = obj.name
        table = getattr(registry, kind)
        if name in table:
            first = registry.owners[(kind, name)]
            registry._note(
                plugin,
                f"{kind[:-1]} {name!r} is already registered by plugin {first!r}; "
                f"the second registration (by {plugin!r}) is ignored",
            )
            return
        table[name] = obj if info.builtin else plugin_checks.guard(obj, plugin)
        registry.owners[(kind, name)] = plugin
        info.registered.setdefault(kind, []).append(name)

    return register


def new_plugin_manager() -> pluggy.PluginManager:
    """A plugin manager that knows bezsurf's hook specifications."""
    pm = pluggy.PluginManager(hooks.PROJECT_NAME)
    pm.add_hookspecs(hooks)
    return pm


def collect(pm: pluggy.PluginManager, infos: Mapping[str, PluginInfo], problems: Iterable[str] = ()) -> Registry:
    """Call every hook implementation of ``pm`` in isolation and gather what they register."""
    registry = Registry(plugins=dict(infos))
    registry.problems.extend(problems)
    _collect_into(registry, pm)
    return registry


def _collect_into(registry: Registry, pm: pluggy.PluginManager) -> None:
    # Call in the order the plugins were loaded (not pluggy's, which is last-registered first
    # and honours tryfirst/trylast), so the built-ins own their names and a later plugin's
    # duplicate is the one refused.
    order = {name: i for i, name in enumerate(_load_order(pm, registry))}
    for hook in HOOK_KINDS:
        caller = getattr(pm.hook, hook)
        for impl in sorted(caller.get_hookimpls(), key=lambda impl: order.get(impl.plugin_name, len(order))):
            plugin = impl.plugin_name
            info = registry.plugins.setdefault(plugin, PluginInfo(name=plugin, source="unknown"))
            if hook not in info.hooks:
                info.hooks.append(hook)
            available = {"register": _register_callback(registry, plugin, hook)}
            try:
                # pluggy passes only the arguments an implementation asks for; so do we
                returned = impl.function(**{arg: available[arg] for arg in impl.argnames})
            except Exception as exc:  # a broken plugin must not take the others down
                registry._note(plugin, f"{hook} raised {plugin_checks.describe_exception(exc)}")
                continue
            if returned is not None:
                registry._note(
                    plugin,
                    f"{hook} returned {type(returned).__name__}; the return value is ignored: "
                    "call register(...) for each object instead",
                )


def _load_order(pm: pluggy.PluginManager, registry: Registry) -> list[str]:
    """Plugin names in load order: the registry's (insertion-ordered) plugins, then any others
    registered with ``pm`` directly, in pluggy's registration order."""
    names = list(registry.plugins)
    names += [name for name, _ in pm.list_name_plugin() if name not in registry.plugins]
    return names


# ----------------------------------------------------------------------------------------------
# finding and loading plugins


def build_registry(
    plugin_objects: Iterable[tuple[str, Any, str]] = (),
    *,
    entry_points: bool = True,
    files: Iterable[str | os.PathLike[str] | PluginFile] = (),
    disabled: Iterable[str] = (),
    warn: bool = True,
) -> Registry:
    """Build a registry from the built-ins, installed entry points, plugin files and objects.

    ``plugin_objects`` are ``(name, module_or_object, source)`` triples, already imported (tests
    use these). ``files`` are paths of plugin files (a bare path counts as ``--plugin``);
    ``disabled`` names plugins to block before they are imported. With ``warn`` every problem
    is also emitted as a :class:`PluginWarning`.

    >>> registry = build_registry(entry_points=False)
    >>> registry.owner("functions", "franke")
    'plugins.functions'
    """
    blocker = _Blocker(disabled)
    registry = Registry()
    pm = new_plugin_manager()

    for module_name in BUILTIN_MODULES:
        info = PluginInfo(name=module_name, source="built-in", builtin=True, origin="built-in")
        if blocker.matches(module_name):
            registry._note(None, f"{ENV_DISABLE}: built-in plugin {module_name!r} cannot be disabled")
        try:
            module = importlib.import_module(module_name)
        except Exception as exc:  # a broken built-in is our bug, but must not stop the rest
            info.status = "failed"
            _add_info(registry, info)
            registry._note(module_name, f"failed to import: {plugin_checks.describe_exception(exc)}")
            continue
        _register(registry, pm, module, info)

    if entry_points:
        for ep in _entry_points():
            dist = ep.dist.name if ep.dist is not None else None
            info = PluginInfo(name=ep.name, source=f"entry point {ep.value} ({dist or '?'})",
                              version=ep.dist.version if ep.dist is not None else None,
                              origin="entry point", distribution=dist)
            if blocker.matches(ep.name, dist):
                info.status = "disabled"
                _add_info(registry, info)
                continue
            if ep.name in registry.plugins:
                _name_taken(registry, info)
                continue
            try:
                obj = ep.load()
            except (Exception, SystemExit) as exc:  # reported, never fatal
                info.status = "failed"
                _add_info(registry, info)
                registry._note(ep.name, f"failed to load entry point {ep.value}: {plugin_checks.describe_exception(exc)}")
                continue
            _register(registry, pm, obj, info)

    for name, obj, source in plugin_objects:
        info = PluginInfo(name=name, source=source)
        if blocker.matches(name):
            info.status = "disabled"
            _add_info(registry, info)
        elif name in registry.plugins:
            _name_taken(registry, info)
        else:
            _register(registry, pm, obj, info)

    seen: set[Path] = set()
    for item in files:
        spec = item if isinstance(item, PluginFile) else PluginFile(os.fspath(item))
        _load_file(registry, pm, spec, blocker, seen)

    _collect_into(registry, pm)
    for name in blocker.unused():
        known = ", ".join(sorted(registry.plugins)) or "none"
        registry._note(None, f"{ENV_DISABLE} names {name!r}, but no plugin has that name (plugins: {known})")
    if warn:
        for text in registry.problems:
            warnings.warn(text, PluginWarning, stacklevel=2)
    return registry


def _entry_points() -> list[Any]:
    from importlib.metadata import entry_points

    return list(entry_points(group=hooks.PROJECT_NAME))


def _add_info(registry: Registry, info: PluginInfo) -> None:
    registry.plugins[info.name] = info


def _name_taken(registry: Registry, info: PluginInfo) -> None:
    """Two plugins with one name: the second is not loaded (and listed under its source)."""
    first = registry.plugins[info.name]
    key = f"{info.name} ({info.source})"
    info.status = "failed"
    registry.plugins[key] = info
    registry._note(key, f"plugin name {info.name!r} is already taken by {first.source}; not loaded")


def _register(registry: Registry, pm: pluggy.PluginManager, obj: Any, info: PluginInfo) -> None:
    """Register ``obj`` with pluggy under ``info.name`` and check it implements something."""
    _add_info(registry, info)
    try:
        pm.register(obj, name=info.name)
    except Exception as exc:  # pluggy refuses bad signatures and objects registered twice
        info.status = "failed"
        registry._note(info.name, f"cannot be registered: {exc}")
        if pm.get_plugin(info.name) is not None:  # pluggy may have kept the hooks before the bad one
            pm.unregister(name=info.name)
        return
    for problem in _lint(pm, obj, info.name):
        registry._note(info.name, problem)


def _lint(pm: pluggy.PluginManager, obj: Any, name: str) -> list[str]:
    """Mistakes that would otherwise pass silently: a misspelt hook, a missing decorator."""
    implemented = {caller.name for caller in pm.get_hookcallers(obj) or ()}
    problems = []
    for attribute in dir(obj):
        if not attribute.startswith(f"{hooks.PROJECT_NAME}_") or not callable(getattr(obj, attribute, None)):
            continue
        if attribute not in HOOK_KINDS:
            close = difflib.get_close_matches(attribute, list(HOOK_KINDS), n=1)
            hint = f" (did you mean {close[0]}?)" if close else ""
            problems.append(f"{attribute} is not a bezsurf hook{hint}; it is never called")
        elif attribute not in implemented:
            problems.append(f"{attribute} is not decorated with @engine.hookimpl; it is never called")
    if not implemented & set(HOOK_KINDS) and not problems:
        problems.append("implements no bezsurf hooks (" + ", ".join(HOOK_KINDS) + ")")
    return problems


def _load_file(registry: Registry, pm: pluggy.PluginManager, spec: PluginFile,
               blocker: "_Blocker", seen: set[Path]) -> None:
    given = Path(spec.path).expanduser()
    path = given.resolve()
    if path in seen:  # named twice (say in BEZSURF_PLUGINS and --plugin): load once
        return
    seen.add(path)
    stem = path.stem
    name = stem if stem not in registry.plugins else str(path)
    info = PluginInfo(name=name, source=str(path), origin=spec.origin, path=str(path))
    if blocker.matches(stem, spec.path, str(path)):
        info.status = "disabled"
        _add_info(registry, info)
        return
    where = "--plugin" if spec.origin == ORIGIN_COMMAND_LINE else spec.origin
    if not path.is_file():
        problem = "is a directory" if path.is_dir() else "does not exist"
        info.status = "failed"
        _add_info(registry, info)
        registry._note(name, f"plugin file {spec.path} ({where}) {problem}; give the path of a .py file")
        return
    if path.suffix != ".py":
        info.status = "failed"
        _add_info(registry, info)
        registry._note(name, f"plugin file {spec.path} ({where}) is not a Python file (.py)")
        return
    try:
        module = _import_file(path)
    except (Exception, SystemExit) as exc:
        info.status = "failed"
        _add_info(registry, info)
        registry._note(name, f"plugin file {spec.path} failed to import: {plugin_checks.describe_exception(exc)}")
        return
    version = getattr(module, "__version__", None)
    info.version = version if isinstance(version, str) else None
    _register(registry, pm, module, info)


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


class _Blocker:
    """Names from ``BEZSURF_DISABLE_PLUGINS``, compared case-insensitively, with ``-``, ``_``
    and ``.`` equivalent (as distribution names are); remembers which names matched."""

    def __init__(self, names: Iterable[str]):
        self._names = {self._key(n): n.strip() for n in names if n.strip()}
        self._used: set[str] = set()

    @staticmethod
    def _key(name: str) -> str:
        return re.sub(r"[-_.]+", "-", name.strip()).lower()

    def matches(self, *candidates: str | None) -> bool:
        """Whether any candidate (a plugin's names: entry point, distribution, stem, path) is blocked."""
        hits = {self._key(c) for c in candidates if c} & self._names.keys()
        self._used |= hits
        return bool(hits)

    def unused(self) -> list[str]:
        return [original for key, original in self._names.items() if key not in self._used]


# ----------------------------------------------------------------------------------------------
# the process-wide registry


def environment_files(environ: Mapping[str, str] | None = None) -> list[PluginFile]:
    """The plugin files named in ``BEZSURF_PLUGINS`` (``os.pathsep``-separated)."""
    env = os.environ if environ is None else environ
    return [PluginFile(p, origin=ENV_PLUGINS) for p in env.get(ENV_PLUGINS, "").split(os.pathsep) if p.strip()]


def environment_disabled(environ: Mapping[str, str] | None = None) -> list[str]:
    """The plugin names in ``BEZSURF_DISABLE_PLUGINS`` (comma-separated)."""
    env = os.environ if environ is None else environ
    return [n.strip() for n in env.get(ENV_DISABLE, "").split(",") if n.strip()]


def configure(paths: Sequence[str | os.PathLike[str]] = (), *, strict: bool = True,
              environ: Mapping[str, str] | None = None,
              on_problem: Callable[[str], None] | None = None) -> Registry:
    """Rebuild the process-wide registry for this run; the CLI calls this with ``--plugin`` paths.

    Loads the built-ins, installed entry points, the files in ``BEZSURF_PLUGINS`` and then
    ``paths``, skipping those blocked by ``BEZSURF_DISABLE_PLUGINS``. Problems are warnings,
    except that with ``strict`` a problem of a file in ``paths`` raises :class:`PluginError`
    (after installing the registry): the user asked for that file, so it failing is an error,
    whereas a broken installed plugin should not break commands that do not use it.

    The other problems are emitted as :class:`PluginWarning`, or passed to ``on_problem`` if
    given (the CLI prints them as ``bezsurf: warning: ...``).
    """
    files = [*environment_files(environ), *(PluginFile(os.fspath(p), ORIGIN_COMMAND_LINE) for p in paths)]
    registry = build_registry(files=files, disabled=environment_disabled(environ), warn=False)
    set_default_registry(registry)
    fatal = registry.requested_problems() if strict else []
    # the fatal ones are in the error raised below; don't print them twice
    silenced = tuple(f"plugin {info.name!r}: " for info in registry.plugins.values() if info.requested) if fatal else ()
    for text in registry.problems:
        if silenced and text.startswith(silenced):
            continue
        if on_problem is not None:
            on_problem(text)
        else:
            warnings.warn(text, PluginWarning, stacklevel=2)
    if fatal:
        raise PluginError("; ".join(fatal))
    return registry


_default: Registry | None = None
_default_lock = threading.Lock()


def default_registry() -> Registry:
    """The process-wide registry, built on first use (honouring the environment variables)."""
    global _default
    with _default_lock:
        if _default is None:
            _default = build_registry(files=environment_files(), disabled=environment_disabled())
        return _default


def set_default_registry(registry: Registry | None) -> None:
    """Replace (or with ``None`` reset) the process-wide registry; used by the CLI and tests."""
    global _default
    with _default_lock:
        _default = registry
