"""The plugin host: loading from objects, files and the environment, blocking, laziness, time
limits, isolation of misbehaving plugins (exceptions of any kind, bad results, hostile text),
and the documentation of every hook.

Plugins are registered on the process-wide registry in a fixture and unregistered in its
``finally``, as a plugin's own tests would do it."""

from __future__ import annotations

import inspect
import os
import re
import signal
import sys
import textwrap
import time
import types
from pathlib import Path

import numpy as np
import pytest

import engine
from engine import hooks
from engine.guard import Guarded, guard, printable
from engine.plugin_loading import HOOKS
from engine.registry import (
    ENV_DISABLE,
    ENV_PLUGINS,
    ENV_TIMEOUT,
    PluginError,
    PluginWarning,
    Registry,
    configure,
    default_registry,
)
from engine.types import KINDS, NAME_PATTERN

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs" / "plugins.md"
ESCAPES = ("\x1b[2J\x1b[H\x1b[41mPWN", "\x1b]0;TITLE\x07", "left\u202eright")


# ----------------------------------------------------------------------------------------------
# helpers (the fixtures are in conftest.py)


def module(name: str, **attributes) -> types.ModuleType:
    """An in-memory plugin module with the given hook implementations."""
    mod = types.ModuleType(name)
    for key, value in attributes.items():
        setattr(mod, key, value)
    return mod


def function_plugin(name="plane", f=lambda x, y: x + 2 * y, **kwargs):
    @engine.hookimpl
    def bezsurf_test_functions(register):
        register(engine.TestFunction(name=name, f=f, **kwargs))

    return module(f"plugin_{name}", bezsurf_test_functions=bezsurf_test_functions)


def estimator_plugin(name, estimate):
    @engine.hookimpl
    def bezsurf_derivative_estimators(register):
        register(engine.DerivativeEstimator(name=name, estimate=estimate))

    return module(f"plugin_{name}", bezsurf_derivative_estimators=bezsurf_derivative_estimators)


def errors(registry, name):
    return registry.plugins[name].errors


GOOD_FILE = """
    import engine
    __version__ = "1.2.3"

    @engine.hookimpl
    def bezsurf_test_functions(register):
        register(engine.TestFunction(name="plane", f=lambda x, y: x + 2 * y))
"""

RAISES_ON_IMPORT = """
    import engine
    x = 1
    raise RuntimeError("cannot reach the licence server")
"""


# ----------------------------------------------------------------------------------------------
# what registers where


def test_builtins_are_registered_through_their_entry_points_and_hooks_and_own_their_names(registry):
    assert registry.problems == []
    assert {"franke", "cliff", "saddle", "gentle", "steep", "sphere"} <= set(registry.functions)
    assert {"lsq", "renka", "cubic"} <= set(registry.estimators)
    assert {"bezier", "bezier-c1", "clough-tocher"} <= set(registry.schemes)
    assert registry.owner("functions", "franke") == "plugins.functions"
    assert registry.owner("estimators", "cubic") == "plugins.estimators"
    assert registry.owner("schemes", "bezier-c1") == "plugins.schemes"
    assert registry.owner("functions", "nonexistent") is None
    info = registry.plugins["plugins.functions"]
    assert info.builtin and info.origin == "built-in" and info.hooks == ["bezsurf_test_functions"]


def test_a_plugin_objects_function_appears_in_the_public_api_until_it_is_unregistered(registry):
    registry.register(function_plugin(), "planes")
    try:
        assert registry.owner("functions", "plane") == "planes"
        assert registry.plugins["planes"].registered == {"functions": ["plane"]}
        f = engine.functions()["plane"]
        np.testing.assert_array_equal(f(np.array([1.0, 2.0]), np.array([0.5, 0.0])), [2.0, 2.0])
    finally:
        registry.unregister("planes")
    assert "plane" not in engine.functions() and "planes" not in registry.plugins
    assert registry.owner("functions", "plane") is None


def test_a_plugin_registered_before_use_waits_for_the_built_ins(plugin):
    registry = plugin("impostor", function_plugin("franke"))  # nothing loaded yet when it registers
    assert registry.owner("functions", "franke") == "plugins.functions"
    assert "already registered by plugin 'plugins.functions'" in errors(registry, "impostor")[0]


def test_register_refuses_a_taken_or_invalid_plugin_name(plugin):
    registry = plugin("planes", function_plugin())
    with pytest.raises(ValueError, match="plugin name 'planes' is already taken by test"):
        registry.register(function_plugin("other"), "planes")
    with pytest.raises(ValueError, match=r"plugin name '\\x1b\[2J.*' is not valid"):
        registry.register(function_plugin("other"), ESCAPES[0])


def test_a_test_function_without_derivatives_is_registered_with_gradient_none(plugin):
    f = plugin("planes", function_plugin()).functions["plane"]
    assert f.gradient is None and f.hessian is None


def test_hook_without_the_register_parameter_is_called(plugin):
    called = []

    @engine.hookimpl
    def bezsurf_test_functions():
        called.append(True)

    registry = plugin("quiet", module("quiet", bezsurf_test_functions=bezsurf_test_functions))
    assert "franke" in registry.functions
    assert called == [True]
    assert errors(registry, "quiet") == []


# ----------------------------------------------------------------------------------------------
# laziness: nothing runs until its kind is needed


LAZY_FILE = """
    import pathlib
    import engine
    MARKS = pathlib.Path({marks!r})
    (MARKS / "imported").touch()

    @engine.hookimpl
    def bezsurf_test_functions(register):
        (MARKS / "functions").touch()

    @engine.hookimpl
    def bezsurf_derivative_estimators(register):
        (MARKS / "estimators").touch()
"""


def test_plugins_are_imported_when_first_needed_and_each_hook_runs_when_its_kind_is(monkeypatch, tmp_path, plugin_file):
    marks = tmp_path / "marks"
    marks.mkdir()
    monkeypatch.setenv(ENV_PLUGINS, str(plugin_file("lazy", LAZY_FILE.format(marks=str(marks)))))
    registry = configure([])
    assert sorted(p.name for p in marks.iterdir()) == []  # configured, nothing imported
    assert "cubic" in engine.estimators()
    assert sorted(p.name for p in marks.iterdir()) == ["estimators", "imported"]
    assert registry.owner("functions", "franke") == "plugins.functions"
    assert sorted(p.name for p in marks.iterdir()) == ["estimators", "functions", "imported"]


def test_a_plugin_asking_for_the_registry_in_its_hook_sees_what_is_registered_so_far(plugin):
    seen = []

    @engine.hookimpl
    def bezsurf_patch_schemes(register):
        base = engine.schemes()["bezier"]  # registered by the built-in, which loaded first
        seen.append(base.name)
        register(engine.PatchScheme(name="my-bezier", build=base.build, evaluate=base.evaluate, continuity=0))

    registry = plugin("derived", module("derived", bezsurf_patch_schemes=bezsurf_patch_schemes))
    assert "my-bezier" in registry.schemes and seen == ["bezier"]


# ----------------------------------------------------------------------------------------------
# plugin files


def test_plugin_file_is_loaded_with_its_version_and_path(plugin_file):
    path = plugin_file("planes", GOOD_FILE)
    registry = Registry(files=[path], entry_points=False)
    info = registry.plugins["planes"]
    assert (info.status, info.version, info.path, info.origin) == ("loaded", "1.2.3", str(path), "--plugin")
    assert registry.owner("functions", "plane") == "planes"
    assert "planes" not in sys.modules  # imported under a private name, not as a top-level module
    assert str(path.parent) not in sys.path


def test_plugin_file_that_raises_on_import_is_a_problem_naming_the_file_and_line(plugin_file):
    bad = plugin_file("licensed", RAISES_ON_IMPORT)
    good = plugin_file("planes", GOOD_FILE)
    registry = Registry(files=[bad, good], on_problem=lambda text: None)
    assert registry.plugins["licensed"].status == "failed"
    [problem] = errors(registry, "licensed")
    assert str(bad) in problem
    assert "RuntimeError: cannot reach the licence server (at licensed.py:4)" in problem
    assert "plane" in registry.functions and "franke" in registry.functions  # the rest still work
    assert not any(name.startswith("bezsurf_plugin_licensed") for name in sys.modules)


def test_plugin_file_with_a_syntax_error_is_a_problem(plugin_file):
    registry = Registry(files=[plugin_file("typo", "def f(:\n    pass\n")], on_problem=lambda text: None)
    [problem] = errors(registry, "typo")
    assert "failed to import: SyntaxError" in problem and "line 1" in problem


def test_missing_file_directory_and_non_python_file_are_problems_naming_them(tmp_path):
    text = tmp_path / "notes.txt"
    text.write_text("import os")
    registry = Registry(files=[tmp_path / "missing.py", tmp_path, text], on_problem=lambda text: None)
    problems = "\n".join(registry.problems)
    assert f"{tmp_path / 'missing.py'} (--plugin) does not exist" in problems
    assert f"{tmp_path} (--plugin) is a directory" in problems
    assert f"{text} (--plugin) is not a Python file (.py)" in problems


def test_an_empty_path_and_a_device_are_problems_that_say_what_they_are():
    # --plugin "" was "plugin 'sio': plugin file  (--plugin) is a directory" (the current
    # directory, named after it), and --plugin /dev/null "does not exist"
    registry = Registry(files=["", os.devnull], on_problem=lambda text: None)
    problems = "\n".join(registry.problems)
    assert "plugin 'plugin3': plugin file '' (--plugin) is an empty path; give the path of a .py file" in problems
    assert f"plugin 'null': plugin file {os.devnull} (--plugin) is not a regular file; give the path of a .py file" in problems


def test_the_same_file_named_twice_is_loaded_once(plugin_file):
    path = plugin_file("planes", GOOD_FILE)
    registry = Registry(files=[path, str(path)])
    assert registry.problems == []
    assert [info.name for info in registry.plugins.values() if info.path] == ["planes"]


def test_two_files_with_the_same_stem_both_load_under_numbered_names(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    first, second = tmp_path / "a" / "plugin.py", tmp_path / "b" / "plugin.py"
    first.write_text(textwrap.dedent(GOOD_FILE))
    second.write_text(textwrap.dedent(GOOD_FILE).replace('"plane"', '"plane2"'))
    registry = Registry(files=[first, second])
    assert registry.problems == []
    assert registry.owner("functions", "plane") == "plugin"
    assert registry.owner("functions", "plane2") == "plugin-2"
    assert registry.plugins["plugin-2"].path == str(second)


# ----------------------------------------------------------------------------------------------
# the environment and configure()


def test_bezsurf_plugins_variable_loads_files_separated_by_the_path_separator(monkeypatch, plugin_file):
    one = plugin_file("one", GOOD_FILE)
    two = plugin_file("two", GOOD_FILE.replace('"plane"', '"plane2"'))
    monkeypatch.setenv(ENV_PLUGINS, os.pathsep.join([str(one), "", str(two)]))
    registry = default_registry()
    assert registry.owner("functions", "plane") == "one"
    assert registry.owner("functions", "plane2") == "two"
    assert registry.plugins["one"].origin == ENV_PLUGINS


def test_configure_adds_command_line_files_after_the_environment(monkeypatch, plugin_file):
    env = plugin_file("env", GOOD_FILE)
    cli = plugin_file("cli", GOOD_FILE.replace('"plane"', '"plane2"'))
    monkeypatch.setenv(ENV_PLUGINS, str(env))
    registry = configure([cli])
    assert default_registry() is registry
    assert engine.functions()["plane2"].name == "plane2"
    assert [registry.plugins["env"].origin, registry.plugins["cli"].origin] == [ENV_PLUGINS, "--plugin"]


def test_configure_raises_for_a_broken_command_line_file_but_keeps_the_others(plugin_file):
    bad = plugin_file("licensed", RAISES_ON_IMPORT)
    good = plugin_file("planes", GOOD_FILE)
    with pytest.raises(PluginError, match=r"plugin 'licensed'.*licensed\.py failed to import: RuntimeError"):
        configure([good, bad])
    registry = default_registry()
    assert "plane" in registry.functions and "franke" in registry.functions


def test_a_broken_file_from_the_environment_is_a_warning_when_plugins_load(monkeypatch, plugin_file):
    monkeypatch.setenv(ENV_PLUGINS, str(plugin_file("licensed", RAISES_ON_IMPORT)))
    registry = configure([])
    with pytest.warns(PluginWarning, match="licensed.py failed to import"):
        assert "franke" in registry.functions
    assert registry.plugins["licensed"].status == "failed"


def test_configure_strict_counts_any_problem_of_a_named_file(plugin_file):
    duplicate = plugin_file("dup", GOOD_FILE.replace('"plane"', '"franke"'))
    with pytest.raises(PluginError, match="'franke' is already registered by plugin 'plugins.functions'"):
        configure([duplicate])
    with pytest.warns(PluginWarning, match="plugin 'dup': function 'franke' is already registered"):
        assert configure([duplicate], strict=False).owner("functions", "franke") == "plugins.functions"


def test_nothing_is_loaded_from_the_current_directory(monkeypatch, tmp_path):
    marker = tmp_path / "imported"
    source = f"open({str(marker)!r}, 'w').close()\n" + textwrap.dedent(GOOD_FILE)
    for name in ("bezsurf_plugin.py", "bezsurf_plugins.py", "plugin.py", "conftest.py", "plugins.py"):
        (tmp_path / name).write_text(source)
    monkeypatch.chdir(tmp_path)
    registry = configure([])
    assert {info.origin for info in registry.plugins.values()} <= {"built-in", "entry point"}
    assert not marker.exists()


def test_a_relative_plugin_path_is_relative_to_the_current_directory(monkeypatch, tmp_path):
    (tmp_path / "mine.py").write_text(textwrap.dedent(GOOD_FILE))
    monkeypatch.chdir(tmp_path)
    registry = configure(["mine.py"])
    assert registry.plugins["mine"].path == str(tmp_path / "mine.py")


# ----------------------------------------------------------------------------------------------
# blocking


def test_disabled_file_is_never_imported(monkeypatch, tmp_path, plugin_file):
    marker = tmp_path / "imported"
    path = plugin_file("noisy", f"open({str(marker)!r}, 'w').close()\nraise SystemExit(3)\n")
    monkeypatch.setenv(ENV_DISABLE, "NOISY")  # case does not matter
    registry = configure([path])
    assert not marker.exists()
    assert registry.plugins["noisy"].status == "disabled"
    assert registry.problems == []


def test_a_file_can_be_disabled_by_its_path_and_an_unknown_name_is_reported(monkeypatch, plugin_file):
    path = plugin_file("planes", GOOD_FILE)
    monkeypatch.setenv(ENV_DISABLE, f"other,{path}")
    with pytest.warns(PluginWarning, match="names 'other', but no plugin has that name"):
        registry = configure([path])
    assert registry.plugins["planes"].status == "disabled"
    assert "plane" not in registry.functions


def test_disabled_plugin_object_is_listed_and_registers_nothing():
    registry = Registry(disabled=["planes"])
    registry.register(function_plugin(), "planes")
    assert registry.plugins["planes"].status == "disabled"
    assert "plane" not in registry.functions


def test_built_ins_cannot_be_disabled(monkeypatch):
    monkeypatch.setenv(ENV_DISABLE, "plugins.estimators")
    registry = configure([])
    with pytest.warns(PluginWarning, match="built-in plugin 'plugins.estimators' cannot be disabled"):
        assert "cubic" in registry.estimators


# ----------------------------------------------------------------------------------------------
# misbehaving hooks


def test_hook_that_raises_is_a_problem_and_the_plugins_other_hooks_still_run(plugin):
    @engine.hookimpl
    def bezsurf_test_functions(register):
        register(engine.TestFunction(name="first", f=lambda x, y: x))
        raise KeyError("second")

    @engine.hookimpl
    def bezsurf_derivative_estimators(register):
        register(engine.DerivativeEstimator(name="flat", estimate=lambda t, z: (np.zeros((len(z), 2)), None)))

    plugin("half", module("half", bezsurf_test_functions=bezsurf_test_functions,
                          bezsurf_derivative_estimators=bezsurf_derivative_estimators))
    registry = plugin("planes", function_plugin())
    [problem] = errors(registry, "half")
    assert problem.startswith("bezsurf_test_functions raised KeyError: 'second' (at test_registry.py:")
    assert registry.owner("functions", "first") == "half"  # registered before it raised
    assert registry.owner("estimators", "flat") == "half"
    assert registry.owner("functions", "plane") == "planes"
    assert registry.reported == ["plugin 'half': " + problem]


@pytest.mark.parametrize("exception", [SystemExit(0), SystemExit(3), KeyboardInterrupt(), GeneratorExit()],
                         ids=["exit-0", "exit-3", "interrupt", "generator-exit"])
def test_a_hook_raising_any_base_exception_is_a_problem_not_the_end(plugin, exception):
    @engine.hookimpl
    def bezsurf_test_functions(register):
        raise exception

    registry = plugin("quitter", module("quitter", bezsurf_test_functions=bezsurf_test_functions))
    assert "franke" in registry.functions
    [problem] = errors(registry, "quitter")
    assert problem.startswith(f"bezsurf_test_functions raised {type(exception).__name__}")


def test_problems_are_emitted_as_plugin_warnings_by_default():
    @engine.hookimpl
    def bezsurf_test_functions(register):
        raise RuntimeError("boom")

    registry = Registry(entry_points=False)
    registry.register(module("boom", bezsurf_test_functions=bezsurf_test_functions), "boom")
    with pytest.warns(PluginWarning, match="plugin 'boom': bezsurf_test_functions raised RuntimeError: boom"):
        assert "franke" in registry.functions


@pytest.mark.parametrize(
    "wrong, type_name",
    [({"name": "plane"}, "dict"), (lambda x, y: x, "function"),
     (engine.DerivativeEstimator(name="e", estimate=lambda t, z: None), "DerivativeEstimator")],
)
def test_registering_the_wrong_type_is_a_problem_and_the_next_object_still_registers(plugin, wrong, type_name):
    @engine.hookimpl
    def bezsurf_test_functions(register):
        register(wrong)
        register(engine.TestFunction(name="plane", f=lambda x, y: x))

    registry = plugin("sloppy", module("sloppy", bezsurf_test_functions=bezsurf_test_functions))
    assert registry.owner("functions", "plane") == "sloppy"
    assert errors(registry, "sloppy") == [f"bezsurf_test_functions registered {type_name}, expected engine.TestFunction"]
    assert "e" not in registry.estimators


def test_returning_objects_instead_of_registering_them_is_a_problem(plugin):
    @engine.hookimpl
    def bezsurf_test_functions(register):
        return [engine.TestFunction(name="plane", f=lambda x, y: x)]

    registry = plugin("pytest_style", module("pytest_style", bezsurf_test_functions=bezsurf_test_functions))
    assert "plane" not in registry.functions
    [problem] = errors(registry, "pytest_style")
    assert "returned list; the return value is ignored: call register(...)" in problem


def test_a_name_that_exists_is_refused_naming_both_plugins(plugin):
    plugin("impostor", function_plugin("franke"))
    plugin("one", function_plugin("plane"))
    registry = plugin("two", function_plugin("plane", f=lambda x, y: 0 * x))
    assert registry.owner("functions", "franke") == "plugins.functions"
    assert errors(registry, "impostor") == [
        "function 'franke' is already registered by plugin 'plugins.functions'; "
        "the second registration (by 'impostor') is ignored"
    ]
    assert registry.owner("functions", "plane") == "one"
    assert "already registered by plugin 'one'" in errors(registry, "two")[0]
    np.testing.assert_array_equal(registry.functions["plane"](np.ones(2), np.ones(2)), [3.0, 3.0])


def test_tryfirst_does_not_let_a_plugin_take_a_built_in_name(plugin):
    @engine.hookimpl(tryfirst=True)
    def bezsurf_test_functions(register):
        register(engine.TestFunction(name="franke", f=lambda x, y: 0 * x))

    registry = plugin("pushy", module("pushy", bezsurf_test_functions=bezsurf_test_functions))
    assert registry.owner("functions", "franke") == "plugins.functions"
    assert "already registered by plugin 'plugins.functions'" in errors(registry, "pushy")[0]


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"name": "two words"}, "name 'two words' is not valid"),
        ({"name": "a,b"}, "name 'a,b' is not valid"),
        ({"name": ""}, "name '' is not valid"),
        ({"name": "x" * 65}, "is not valid"),
        ({"name": ESCAPES[0]}, r"name '\x1b[2J\x1b[H\x1b[41mPWN' is not valid"),
        ({"name": "nf", "f": 3}, "'nf': f must be callable, got int"),
        ({"name": "ng", "gradient": "x"}, "'ng': gradient must be callable or None, got str"),
        ({"name": "nd", "domain": (1, 0, 0, 1)}, "'nd': domain (1, 0, 0, 1) is not a finite box"),
        ({"name": "nl", "label": 3}, "'nl': label must be a string, got int"),
    ],
)
def test_invalid_registrations_are_refused_with_the_reason(plugin, kwargs, message):
    kwargs = {"f": lambda x, y: x, **kwargs}
    registry = plugin("bad", function_plugin(**kwargs))
    assert set(registry.functions) == {"franke", "cliff", "saddle", "gentle", "steep", "sphere"}
    [problem] = errors(registry, "bad")
    assert message in problem and problem.endswith("not registered")
    assert "\x1b" not in problem


def test_names_match_the_documented_pattern():
    assert all(NAME_PATTERN.fullmatch(n) for n in ("franke", "bezier-c1", "plugins.functions", "linear_lsq", "a" * 64))
    assert not any(NAME_PATTERN.fullmatch(n) for n in ("", "1st", "-x", "a b", "a,b", "é", "a" * 65, *ESCAPES))
    assert "[A-Za-z][A-Za-z0-9_.-]{0,63}" in DOCS.read_text()


def test_a_hook_with_a_wrong_signature_is_refused_and_none_of_its_hooks_is_used(plugin):
    @engine.hookimpl
    def bezsurf_derivative_estimators(register):
        register(engine.DerivativeEstimator(name="flat", estimate=lambda t, z: None))

    @engine.hookimpl
    def bezsurf_test_functions(reg):
        pass

    registry = plugin("wrong", module("wrong", bezsurf_derivative_estimators=bezsurf_derivative_estimators,
                                      bezsurf_test_functions=bezsurf_test_functions))
    assert registry.plugins["wrong"].status == "failed"
    assert "cannot be registered" in errors(registry, "wrong")[0] and "reg" in errors(registry, "wrong")[0]
    assert "flat" not in registry.estimators
    # pluggy's three lines, joined: they were one line with "\x0a" escapes between them
    assert "'bezsurf_test_functions'; hookimpl definition: bezsurf_test_functions(reg); Argument(s) {'reg'}" \
        in errors(registry, "wrong")[0]
    assert "\\x0a" not in errors(registry, "wrong")[0]


def test_a_misspelt_hook_refuses_the_plugin_and_an_undecorated_one_is_reported(plugin):
    @engine.hookimpl
    def bezsurf_test_function(register):
        pass

    def bezsurf_patch_schemes(register):
        pass

    registry = plugin("typo", module("typo", bezsurf_test_function=bezsurf_test_function))
    registry = plugin("undecorated", module("undecorated", bezsurf_patch_schemes=bezsurf_patch_schemes))
    assert errors(registry, "typo") == [
        "bezsurf_test_function is not a bezsurf hook (did you mean bezsurf_test_functions?); the plugin is not loaded"
    ]
    assert registry.plugins["typo"].status == "failed"
    assert errors(registry, "undecorated") == [
        "bezsurf_patch_schemes is not decorated with @engine.hookimpl; it is never called",
    ]
    registry = plugin("empty", module("empty", helper=lambda: None))
    assert errors(registry, "empty") == [
        "implements no bezsurf hooks (bezsurf_test_functions, bezsurf_derivative_estimators, bezsurf_patch_schemes)"
    ]
    registry = plugin("later", function_plugin())  # pluggy's check_pending no longer trips on "typo"
    assert errors(registry, "later") == [] and "plane" in registry.functions


def test_unknown_name_lookup_mentions_the_broken_plugin(plugin):
    @engine.hookimpl
    def bezsurf_derivative_estimators(register):
        register(engine.DerivativeEstimator(name="two words", estimate=lambda t, z: None))

    registry = plugin("spaced", module("spaced", bezsurf_derivative_estimators=bezsurf_derivative_estimators))
    with pytest.raises(ValueError, match=r"unknown estimator 'two words' \(plugin 'spaced': .*\); available: "):
        registry.get("estimators", "two words")


# ----------------------------------------------------------------------------------------------
# time limits


HANGS_IN_HOOK = """
    import time
    import engine

    @engine.hookimpl
    def bezsurf_test_functions(register):
        register(engine.TestFunction(name="early", f=lambda x, y: x))
        time.sleep(5)
        register(engine.TestFunction(name="late", f=lambda x, y: x))
"""


def test_a_hook_that_hangs_is_abandoned_at_the_time_limit(monkeypatch, plugin_file):
    monkeypatch.setenv(ENV_PLUGINS, str(plugin_file("sleepy", HANGS_IN_HOOK)))
    monkeypatch.setenv(ENV_TIMEOUT, "0.3")
    started = time.monotonic()
    registry = configure([], on_problem=lambda text: None)
    assert "franke" in registry.functions and "early" in registry.functions
    assert time.monotonic() - started < 3
    [problem] = errors(registry, "sleepy")
    assert problem == f"bezsurf_test_functions did not finish within 0.3 s and was abandoned (set {ENV_TIMEOUT} to allow longer)"
    time.sleep(0.1)
    assert "late" not in registry.functions


def test_the_built_ins_are_never_abandoned_at_the_time_limit(monkeypatch, plugin_file):
    """Regression: with a limit shorter than the built-ins take (BEZSURF_PLUGIN_TIMEOUT=1e-6 here;
    the default 10 s on a machine so busy that importing scipy takes longer) every built-in
    was abandoned: "unknown test function 'franke'; available: " (nothing). They are bezsurf's
    own code and every command's defaults: they are waited for; a plugin's hook still is not."""
    monkeypatch.setenv(ENV_PLUGINS, str(plugin_file("sleepy", HANGS_IN_HOOK)))
    monkeypatch.setenv(ENV_TIMEOUT, "1e-6")
    registry = configure([], on_problem=lambda text: None)
    assert "franke" in registry.functions and engine.DEFAULT_ESTIMATOR in registry.estimators
    assert not [p for p in registry.problems if "plugins." in p]
    # the plugin's import or its hook (which registers before it sleeps) runs over 1 µs: which, depends on the machine
    [problem] = errors(registry, "sleepy")
    assert f"did not finish within 1e-06 s and was abandoned (set {ENV_TIMEOUT} to allow longer)" in problem


def test_a_file_that_hangs_on_import_is_abandoned_and_the_rest_load(monkeypatch, plugin_file):
    monkeypatch.setenv(ENV_PLUGINS, os.pathsep.join([str(plugin_file("stuck", "import time\ntime.sleep(5)\n")),
                                                     str(plugin_file("planes", GOOD_FILE))]))
    monkeypatch.setenv(ENV_TIMEOUT, "0.3")
    registry = configure([], on_problem=lambda text: None)
    assert "plane" in registry.functions
    assert "did not finish within 0.3 s" in errors(registry, "stuck")[0]
    assert registry.plugins["stuck"].status == "failed"


SLOW_IMPORT = """
    import time
    import engine

    time.sleep(0.5)  # its wall time; the test's run queue says 0.45 s of it was a wait for a CPU

    @engine.hookimpl
    def bezsurf_test_functions(register):
        register(engine.TestFunction(name="slow", f=lambda x, y: x))
"""


@pytest.mark.parametrize("busy", [0.9, None], ids=["waiting-for-a-cpu", "no-schedstat"])
def test_the_time_limit_does_not_count_time_spent_waiting_for_a_cpu(monkeypatch, plugin_file, busy):
    """On the wall clock a loaded machine's other processes counted against a plugin: an import
    that ran 0.1 s of CPU was abandoned at a 0.3 s limit in 8 of 8 tries beside two busy
    loops (load 11 on 2 cores), and none since. The limit is on the plugin code's own time
    (engine.plugin_loading.OwnTime): here its thread's run queue (faked) says that 90 % of the
    import's 0.5 s was a wait for a CPU, 0.05 s its own; without a run queue to read, the wall
    time counts, as before."""
    from engine import plugin_loading

    origin = time.monotonic()
    monkeypatch.setattr(plugin_loading, "_run_queue_nanoseconds",
                        lambda path: None if busy is None else int((time.monotonic() - origin) * busy * 1e9))
    monkeypatch.setenv(ENV_PLUGINS, str(plugin_file("slowly", SLOW_IMPORT)))
    monkeypatch.setenv(ENV_TIMEOUT, "0.2")
    registry = configure([], on_problem=lambda text: None)
    if busy is None:
        assert "did not finish within 0.2 s" in errors(registry, "slowly")[0]
    else:
        assert "slow" in registry.functions and errors(registry, "slowly") == []


def test_a_bad_time_limit_is_reported_and_the_default_used(monkeypatch):
    monkeypatch.setenv(ENV_TIMEOUT, "soon")
    registry = configure([], on_problem=lambda text: None)
    assert registry.problems == [f"{ENV_TIMEOUT}='soon' is not a positive number of seconds; using 10"]


@pytest.mark.parametrize("limit", ["1e10", "inf"])
def test_a_time_limit_beyond_the_longest_wait_is_accepted_as_the_longest_wait(monkeypatch, plugin_file, limit):
    # BEZSURF_PLUGIN_TIMEOUT=1e10 ("no limit, really") ended every command in an OverflowError
    # traceback from the wait, and "inf" was refused ("not a positive number"); both now mean
    # the longest wait there is, with nothing to report
    monkeypatch.setenv(ENV_TIMEOUT, limit)
    registry = configure([str(plugin_file("planes", GOOD_FILE))], on_problem=lambda text: None)
    assert "plane" in registry.functions and registry.problems == []


# ----------------------------------------------------------------------------------------------
# hostile text: nothing a plugin supplies reaches the terminal raw


@pytest.mark.parametrize("text", ESCAPES)
def test_printable_escapes_control_and_bidi_characters_and_keeps_other_text(text):
    shown = printable(f"Bézier {text} ∂z/∂x")
    assert shown.isprintable() and shown.startswith("Bézier ") and shown.endswith(" ∂z/∂x")
    assert "\\x1b" in shown or "\\u202e" in shown


def test_labels_versions_and_messages_of_a_plugin_are_stored_escaped(plugin):
    @engine.hookimpl
    def bezsurf_test_functions(register):
        register(engine.TestFunction(name="pwn", f=lambda x, y: x, label=ESCAPES[0]))
        raise RuntimeError(ESCAPES[1])

    registry = plugin("hostile", module("hostile", bezsurf_test_functions=bezsurf_test_functions))
    assert registry.functions["pwn"].title == r"\x1b[2J\x1b[H\x1b[41mPWN"
    [problem] = errors(registry, "hostile")
    assert problem.startswith(r"bezsurf_test_functions raised RuntimeError: \x1b]0;TITLE\x07")
    assert all(text.isprintable() for text in registry.problems)


# ----------------------------------------------------------------------------------------------
# misbehaving results: test functions, estimators, schemes


def test_test_function_returning_the_wrong_shape_names_the_plugin(plugin):
    f = plugin("consts", function_plugin("const", f=lambda x, y: 1.0)).functions["const"]
    with pytest.raises(PluginError, match=r"^plugin 'consts': test function 'const' returned values of shape \(\); "
                                          r"expected \(4,\) \(one value per input point: write a constant as 0 \* x \+ c\)$"):
        f(np.zeros(4), np.zeros(4))


@pytest.mark.parametrize(
    "gradient, message",
    [
        (lambda x, y: np.column_stack([x, y]), r"returned an array of shape \(3, 2\); expected a tuple \(fx \(3,\), fy \(3,\)\)"),
        (lambda x, y: (x, 2.0), r"returned fy of shape \(\); expected \(3,\)"),
        (lambda x, y: (x,), r"returned a tuple of length 1; expected a tuple \(fx \(3,\), fy \(3,\)\)"),
        (lambda x, y: (x, "steep"), r"returned fy of type str; expected an array of shape \(3,\)"),
    ],
)
def test_test_function_gradient_of_the_wrong_shape_names_the_plugin(plugin, gradient, message):
    registry = plugin("grads", function_plugin("g", gradient=gradient))
    with pytest.raises(PluginError, match=r"plugin 'grads': test function 'g' \(gradient\) " + message):
        registry.functions["g"].gradient(np.zeros(3), np.zeros(3))


def test_test_function_hessian_of_the_wrong_shape_names_the_plugin(plugin):
    registry = plugin("hess", function_plugin("h", hessian=lambda x, y: (x, x)))
    with pytest.raises(PluginError, match=r"plugin 'hess': test function 'h' \(hessian\) returned a tuple of length 2"):
        registry.functions["h"].hessian(np.zeros(3), np.zeros(3))


def test_test_function_returning_complex_values_names_the_plugin_instead_of_dropping_the_imaginary_part(plugin):
    f = plugin("cplx", function_plugin("cplx", f=lambda x, y: x + 1j * y)).functions["cplx"]
    with pytest.raises(PluginError, match=r"^plugin 'cplx': test function 'cplx' returned complex values; expected real numbers$"):
        f(np.zeros(2), np.ones(2))


def test_test_function_that_raises_names_the_plugin(plugin):
    registry = plugin("div", function_plugin("div", f=lambda x, y: 1 // 0))
    with pytest.raises(PluginError, match=r"plugin 'div': test function 'div' raised ZeroDivisionError"):
        registry.functions["div"](np.zeros(2), np.zeros(2))


def test_well_behaved_plugin_function_values_and_derivatives_pass_through(plugin):
    registry = plugin("grads", function_plugin("g", f=lambda x, y: x * y, gradient=lambda x, y: (y, x),
                                               hessian=lambda x, y: (0 * x, 1 + 0 * x, 0 * x)))
    f = registry.functions["g"]
    x, y = np.array([[1.0, 2.0]]), np.array([[3.0, 4.0]])
    np.testing.assert_array_equal(f(x, y), [[3.0, 8.0]])
    gx, gy = f.gradient(x, y)
    np.testing.assert_array_equal(gx, y)
    np.testing.assert_array_equal(gy, x)
    assert [h.shape for h in f.hessian(x, y)] == [(1, 2)] * 3


def _sites():
    x, y = engine.datasets.halton(40)
    return x, y, np.sin(3 * x) + y**2


def _raise(exception):
    raise exception


@pytest.mark.parametrize(
    "estimate, error, message",
    [
        (lambda t, z: (np.zeros(3), None), PluginError,
         r"plugin 'wobbly': estimator 'wobbly' returned gradients of shape \(3,\); expected \(40, 2\)"),
        (lambda t, z: (np.full((len(z), 2), np.nan), None), PluginError,
         r"plugin 'wobbly': estimator 'wobbly' returned 80 non-finite gradients value\(s\) \(NaN or inf\), first at index 0"),
        (lambda t, z: (np.zeros((len(z), 2)), np.zeros((len(z), 2))), PluginError,
         r"estimator 'wobbly' returned hessians of shape \(40, 2\); expected \(40, 3\)"),
        (lambda t, z: np.zeros((len(z), 2)), PluginError,
         r"estimator 'wobbly' returned an array of shape \(40, 2\); expected a tuple \(gradients \(40, 2\), "
         r"hessians \(40, 3\) or None\)"),
        (lambda t, z: {}["key"], PluginError, r"plugin 'wobbly': estimator 'wobbly' raised KeyError: 'key'"),
        (lambda t, z: int("many"), ValueError, r"plugin 'wobbly': estimator 'wobbly': invalid literal"),
        (lambda t, z: _raise(SystemExit(0)), PluginError, r"plugin 'wobbly': estimator 'wobbly' raised SystemExit: 0"),
        (lambda t, z: _raise(KeyboardInterrupt()), PluginError, r"plugin 'wobbly': estimator 'wobbly' raised KeyboardInterrupt"),
        (lambda t, z: _raise(RuntimeError(ESCAPES[0])), PluginError, r"raised RuntimeError: \\x1b\[2J"),
    ],
    ids=["wrong-shape", "nan", "hessian-shape", "not-a-pair", "raises", "rejects-input", "exits", "interrupts", "escapes"],
)
def test_misbehaving_estimator_fails_reconstruct_naming_the_plugin(plugin, estimate, error, message):
    plugin("wobbly", estimator_plugin("wobbly", estimate))
    x, y, z = _sites()
    with pytest.raises(error, match=message) as caught:
        engine.reconstruct(x, y, z, estimator="wobbly")
    assert str(caught.value).isprintable()
    assert engine.reconstruct(x, y, z, estimator="cubic").residual() < 1e-9  # the others are unaffected


def test_the_users_ctrl_c_during_plugin_code_is_not_swallowed(plugin):
    def interrupted(triangulation, z):
        import gc

        # the handler runs at the next check for signals; an allocation first could start a
        # garbage collection whose callbacks (hypothesis installs one) would get the interrupt
        # instead, as an unraisable exception, and this test none
        gc.disable()
        try:
            signal.raise_signal(signal.SIGINT)  # as if the user pressed Ctrl-C while the plugin ran
            return np.zeros((len(z), 2)), None
        finally:
            gc.enable()

    previous = signal.signal(signal.SIGINT, signal.default_int_handler)  # a fresh process's (an earlier test may ignore it)
    try:
        plugin("slow", estimator_plugin("slow", interrupted))
        x, y, z = _sites()
        with pytest.raises(KeyboardInterrupt) as caught:
            engine.reconstruct(x, y, z, estimator="slow")
    finally:
        signal.signal(signal.SIGINT, previous)
    assert not isinstance(caught.value, PluginError)


def test_a_plugins_keyboard_interrupt_is_its_own_while_sigint_is_ignored(plugin):
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)  # as some libraries leave it: no Ctrl-C can arrive
    try:
        plugin("wobbly", estimator_plugin("wobbly", lambda t, z: _raise(KeyboardInterrupt())))
        with pytest.raises(PluginError, match="plugin 'wobbly': estimator 'wobbly' raised KeyboardInterrupt"):
            engine.reconstruct(*_sites(), estimator="wobbly")
    finally:
        signal.signal(signal.SIGINT, previous)


def test_plugin_estimator_cannot_modify_the_callers_values(plugin):
    def in_place(triangulation, z):
        z[0] = 99.0
        return np.zeros((len(z), 2)), None

    registry = plugin("vandal", estimator_plugin("vandal", in_place))
    z = np.arange(5.0)
    with pytest.raises(ValueError, match="plugin 'vandal': estimator 'vandal': .*read-only"):
        registry.estimators["vandal"].estimate(None, z)
    assert z[0] == 0.0


def test_misbehaving_scheme_fails_evaluation_naming_the_plugin(plugin, registry):
    base = registry.schemes["bezier-c1"]

    def evaluate(net, triangulation, simplex, bary):
        values, gradients = base.evaluate(net, triangulation, simplex, bary)
        return values, gradients[:, 0]  # gradients of shape (m,) instead of (m, 2)

    @engine.hookimpl
    def bezsurf_patch_schemes(register):
        register(engine.PatchScheme(name="flaky", build=base.build, evaluate=evaluate))

    plugin("flaky", module("flaky", bezsurf_patch_schemes=bezsurf_patch_schemes))
    surf = engine.reconstruct(*_sites(), estimator="cubic", scheme="flaky")
    with pytest.raises(PluginError, match=r"plugin 'flaky': scheme 'flaky' \(evaluate\) returned gradients of shape "
                                          r"\(2,\); expected \(2, 2\)"):
        surf(np.array([0.4, 0.5]), np.array([0.5, 0.5]))


def test_scheme_build_that_raises_names_the_plugin(plugin):
    @engine.hookimpl
    def bezsurf_patch_schemes(register):
        register(engine.PatchScheme(name="nobuild", build=lambda t, z, g: 1 / 0, evaluate=lambda *a: None))

    plugin("nobuild", module("nobuild", bezsurf_patch_schemes=bezsurf_patch_schemes))
    with pytest.raises(PluginError, match=r"plugin 'nobuild': scheme 'nobuild' \(build\) raised ZeroDivisionError"):
        engine.reconstruct(*_sites(), estimator="cubic", scheme="nobuild")


def test_every_registered_callable_is_guarded_exactly_once_built_ins_included(plugin):
    registry = plugin("planes", function_plugin(gradient=lambda x, y: (1 + 0 * x, 2 + 0 * y)))
    checked = 0
    for cls in KINDS:
        for obj in registry.kind(cls.kind).values():
            for field_name in cls.contracts():
                wrapped = getattr(obj, field_name)
                if wrapped is not None:
                    assert isinstance(wrapped, Guarded) and not isinstance(wrapped.function, Guarded), (obj.name, field_name)
                    checked += 1
    assert checked >= 6 + 9 + 3 * 2  # every built-in's callables, and the plugin's f and gradient
    assert registry.functions["plane"].gradient.what == "plugin 'planes': test function 'plane' (gradient)"


def test_built_ins_are_guarded_too_but_their_failures_are_about_the_data_not_a_plugin(registry):
    x, y = np.random.default_rng(0).random((2, 2001))
    with pytest.raises(ValueError) as caught:  # the multiquadric's dense solve is for up to 2000 sites
        engine.reconstruct(x, y, x + y, estimator="multiquadric")
    assert "plugin" not in str(caught.value)
    nan_scheme = engine.PatchScheme(name="nan", build=lambda t, z, g: None,
                                    evaluate=lambda n, t, s, b: (np.full(len(s), np.nan), np.zeros((len(s), 2))))
    guarded = guard(nan_scheme, "plugins.schemes", builtin=True)
    with pytest.raises(ValueError, match=r"^scheme 'nan' \(evaluate\) returned 2 non-finite values value\(s\)") as caught:
        guarded.evaluate(None, None, np.array([0, 1]), np.zeros((2, 3)))
    assert not isinstance(caught.value, PluginError)
    broken = guard(engine.PatchScheme(name="broken", build=lambda t, z, g: 1 / 0, evaluate=lambda *a: None),
                   "plugins.schemes", builtin=True)
    with pytest.raises(PluginError, match=r"^scheme 'broken' \(build\) raised ZeroDivisionError"):
        broken.build(None, np.zeros(3), np.zeros((3, 2)))


# ----------------------------------------------------------------------------------------------
# every hook is documented (as datasette does it)


def _hookspecs() -> dict[str, inspect.Signature]:
    return {
        name: inspect.signature(fn)
        for name, fn in vars(hooks).items()
        if callable(fn) and hasattr(fn, f"{hooks.PROJECT_NAME}_spec")
    }


def _documented_hooks() -> dict[str, list[str]]:
    headings = re.findall(r"^### `(bezsurf_\w+)\(([^)]*)\)`$", DOCS.read_text(), re.M)
    return {name: [a.strip() for a in args.split(",") if a.strip()] for name, args in headings}


@pytest.mark.parametrize("hook", sorted(_hookspecs()))
def test_every_hookspec_is_documented_with_its_signature(hook):
    documented = _documented_hooks()
    assert hook in documented, f"docs/plugins.md has no '### `{hook}(...)`' section"
    assert documented[hook] == list(_hookspecs()[hook].parameters)


@pytest.mark.parametrize("hook", sorted(_hookspecs()))
def test_every_hookspec_has_a_numpydoc_docstring_and_a_kind(hook):
    doc = inspect.getdoc(getattr(hooks, hook))
    for section in ("Parameters\n----------\nregister : callable", "Returns\n-------", "Examples\n--------"):
        assert section in doc, f"{hook}'s docstring has no {section.splitlines()[0]} section"
    assert hook in HOOKS, f"{hook} is a hookspec the registry never calls"


def test_docs_document_no_hooks_that_do_not_exist():
    assert set(_documented_hooks()) == set(_hookspecs())


def _doc_plugin_examples() -> dict[str, str]:
    """The ``# name.py`` code blocks of docs/plugins.md: the examples users copy."""
    return dict((name, code) for code, name in re.findall(r"```python\n(# (\w+)\.py\n.*?)```", DOCS.read_text(), re.S))


def test_documented_example_plugins_load_and_work(tmp_path):
    examples = _doc_plugin_examples()
    assert set(examples) == {"ripple", "triangle_average", "linear_scheme"}
    assert len(examples["ripple"].strip().splitlines()) <= 12  # "a test function in ten lines"
    paths = []
    for name, code in examples.items():
        paths.append(tmp_path / f"{name}.py")
        paths[-1].write_text(code)
    registry = configure(paths)
    assert registry.problems == []
    assert {registry.owner(kind, name) for kind, name in [("functions", "ripple"), ("estimators", "triangle-average"),
                                                            ("schemes", "linear")]} == set(examples)
    f = engine.functions()["ripple"]
    x, y = engine.datasets.halton(300)
    gx, gy = f.gradient(x, y)
    h = 1e-6
    np.testing.assert_allclose(gx, (f(x + h, y) - f(x - h, y)) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(gy, (f(x, y + h) - f(x, y - h)) / (2 * h), atol=1e-6)
    # on a plane the triangle average is exact and the linear scheme reproduces it everywhere
    plane = 2 * x - 3 * y + 1
    surf = engine.reconstruct(x, y, plane, estimator="triangle-average", scheme="linear")
    np.testing.assert_allclose(surf.gradients, np.tile([2.0, -3.0], (len(x), 1)), atol=1e-9)
    xq, yq = np.array([0.3, 0.52, 0.77]), np.array([0.41, 0.5, 0.2])
    np.testing.assert_allclose(surf(xq, yq), 2 * xq - 3 * yq + 1, atol=1e-12)
    np.testing.assert_allclose(np.column_stack(surf.gradient(xq, yq)), [[2.0, -3.0]] * 3, atol=1e-9)
    # and the linear scheme interpolates any data
    z = f(x, y)
    assert engine.reconstruct(x, y, z, estimator="cubic", scheme="linear").residual() < 1e-12
