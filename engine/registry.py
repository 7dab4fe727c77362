"""The plugin host: collects test functions, estimators and schemes from every plugin.

Plugins come from three places, and only these (plugins run code, so nothing is picked up from
the current directory implicitly):

1. the built-ins in the ``plugins`` package, registered through the same hooks as anyone's;
2. installed distributions exposing the entry-point group ``bezsurf``;
3. files the user names (``bezsurf --plugin FILE``, the ``BEZSURF_PLUGINS`` variable).

Each hook implementation is called on its own with a ``register`` callback bound to its plugin,
so the registry knows who registered what, a name registered twice is reported naming both
plugins, and one plugin that raises does not take the others down: its problem is recorded in
:attr:`Registry.problems` and shown to the user.
"""

from __future__ import annotations

import threading
import warnings
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Callable, Iterable, Mapping

import pluggy

from engine import hooks
from engine.types import DerivativeEstimator, PatchScheme, TestFunction

#: hook name -> (registry kind, value type it must register)
HOOK_KINDS: dict[str, tuple[str, type]] = {
    "bezsurf_test_functions": ("functions", TestFunction),
    "bezsurf_derivative_estimators": ("estimators", DerivativeEstimator),
    "bezsurf_patch_schemes": ("schemes", PatchScheme),
}

BUILTIN_MODULES = ("plugins.functions", "plugins.estimators", "plugins.schemes")


class PluginError(Exception):
    """A plugin failed to load, raised in a hook, or registered something invalid."""


class PluginWarning(UserWarning):
    """Emitted when a plugin problem is recorded instead of raised."""


@dataclass
class PluginInfo:
    """What the registry knows about one plugin, for ``bezsurf plugins``."""

    name: str
    source: str
    version: str | None = None
    builtin: bool = False
    hooks: list[str] = field(default_factory=list)
    registered: dict[str, list[str]] = field(default_factory=dict)
    errors: list[str] = field(default_factory=list)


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

    def record_problem(self, plugin: str, message: str) -> None:
        text = f"plugin {plugin!r}: {message}"
        self.problems.append(text)
        if plugin in self.plugins:
            self.plugins[plugin].errors.append(message)
        warnings.warn(text, PluginWarning, stacklevel=3)


def _register_callback(registry: Registry, plugin: str, hook: str) -> Callable[[Any], None]:
    kind, value_type = HOOK_KINDS[hook]

    def register(obj: Any) -> None:
        if not isinstance(obj, value_type):
            registry.record_problem(
                plugin,
                f"{hook} registered {type(obj).__name__}, expected engine.{value_type.__name__}",
            )
            return
        name = obj.name
        if not isinstance(name, str) or not name:
            registry.record_problem(plugin, f"{hook} registered an object without a name")
            return
        table = getattr(registry, kind)
        if name in table:
            first = registry.owners[(kind, name)]
            registry.record_problem(
                plugin,
                f"{kind[:-1]} {name!r} is already registered by plugin {first!r}; "
                f"the second registration (by {plugin!r}) is ignored",
            )
            return
        table[name] = obj
        registry.owners[(kind, name)] = plugin
        registry.plugins[plugin].registered.setdefault(kind, []).append(name)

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
    for hook in HOOK_KINDS:
        caller = getattr(pm.hook, hook)
        # pluggy calls the most recently registered first; register in plugin order instead,
        # so the built-ins own their names and a later plugin's duplicate is the one refused.
        for impl in reversed(caller.get_hookimpls()):
            plugin = impl.plugin_name
            info = registry.plugins.setdefault(plugin, PluginInfo(name=plugin, source="unknown"))
            if hook not in info.hooks:
                info.hooks.append(hook)
            try:
                impl.function(register=_register_callback(registry, plugin, hook))
            except Exception as exc:  # a broken plugin must not take the others down
                registry.record_problem(plugin, f"{hook} raised {type(exc).__name__}: {exc}")
    return registry


def build_registry(
    plugin_objects: Iterable[tuple[str, Any, str]] = (),
    *,
    entry_points: bool = True,
) -> Registry:
    """Build a registry from the built-ins, installed entry points and extra plugin objects.

    ``plugin_objects`` are ``(name, module_or_object, source)`` triples, already imported.
    """
    import importlib

    pm = new_plugin_manager()
    infos: dict[str, PluginInfo] = {}
    for module_name in BUILTIN_MODULES:
        module = importlib.import_module(module_name)
        pm.register(module, name=module_name)
        infos[module_name] = PluginInfo(name=module_name, source="built-in", builtin=True)
    problems: list[str] = []
    if entry_points:
        for dist_name, ep_name, obj, version, error in _iter_entry_points():
            if error is not None:
                problems.append(f"plugin {ep_name!r}: failed to load entry point: {error}")
                infos[ep_name] = PluginInfo(name=ep_name, source=f"entry point ({dist_name})",
                                            version=version, errors=[error])
                continue
            pm.register(obj, name=ep_name)
            infos[ep_name] = PluginInfo(name=ep_name, source=f"entry point ({dist_name})", version=version)
    for name, obj, source in plugin_objects:
        pm.register(obj, name=name)
        infos[name] = PluginInfo(name=name, source=source)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PluginWarning)
        registry = collect(pm, infos)
    registry.problems[:0] = problems
    for text in registry.problems:
        warnings.warn(text, PluginWarning, stacklevel=2)
    return registry


def _iter_entry_points():
    """Yield (distribution, entry point name, loaded object or None, version, error or None)."""
    from importlib.metadata import entry_points

    for ep in entry_points(group=hooks.PROJECT_NAME):
        dist = ep.dist.name if ep.dist is not None else "?"
        version = ep.dist.version if ep.dist is not None else None
        try:
            obj = ep.load()
        except Exception as exc:  # reported, never fatal
            yield dist, ep.name, None, version, f"{type(exc).__name__}: {exc}"
        else:
            yield dist, ep.name, obj, version, None


_default: Registry | None = None
_default_lock = threading.Lock()


def default_registry() -> Registry:
    """The process-wide registry, built on first use."""
    global _default
    with _default_lock:
        if _default is None:
            _default = build_registry()
        return _default


def set_default_registry(registry: Registry | None) -> None:
    """Replace (or with ``None`` reset) the process-wide registry; used by the CLI and tests."""
    global _default
    with _default_lock:
        _default = registry
