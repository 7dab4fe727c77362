"""The plugin host: loading from objects, files and the environment, blocking, isolation of
misbehaving plugins, checks on what plugins return, and the documentation of every hook."""

from __future__ import annotations

import inspect
import os
import re
import sys
import textwrap
import types
import warnings
from pathlib import Path

import numpy as np
import pytest

import engine
from engine import hooks, plugin_checks
from engine.registry import (
    ENV_DISABLE,
    ENV_PLUGINS,
    HOOK_KINDS,
    PluginError,
    PluginWarning,
    build_registry,
    configure,
    default_registry,
    set_default_registry,
)

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs" / "plugins.md"


# ----------------------------------------------------------------------------------------------
# fixtures


@pytest.fixture(autouse=True)
def clean_environment(monkeypatch):
    """No plugin variables from the developer's shell; the default registry reset afterwards."""
    monkeypatch.delenv(ENV_PLUGINS, raising=False)
    monkeypatch.delenv(ENV_DISABLE, raising=False)
    try:
        yield
    finally:
        set_default_registry(None)


@pytest.fixture
def plugin_file(tmp_path):
    """Write a plugin file: ``plugin_file("name", source) -> Path``."""

    def write(name: str, source: str) -> Path:
        path = tmp_path / f"{name}.py"
        path.write_text(textwrap.dedent(source))
        return path

    return write


def module(name: str, **attributes) -> types.ModuleType:
    """An in-memory plugin module with the given hook implementations."""
    mod = types.ModuleType(name)
    for key, value in attributes.items():
        setattr(mod, key, value)
    return mod


def build(*objects, **kwargs):
    """A registry with the built-ins plus ``(name, object)`` plugins, collecting warnings."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PluginWarning)
        return build_registry([(name, obj, "test") for name, obj in objects], entry_points=False, **kwargs)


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


def test_builtins_are_registered_through_the_hooks_and_own_their_names():
    registry = build()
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


def test_a_plugin_objects_function_appears_in_the_public_api_with_its_owner():
    registry = build(("planes", function_plugin()))
    set_default_registry(registry)
    assert "plane" in engine.functions()
    assert registry.owner("functions", "plane") == "planes"
    assert registry.plugins["planes"].registered == {"functions": ["plane"]}
    f = engine.functions()["plane"]
    np.testing.assert_array_equal(f(np.array([1.0, 2.0]), np.array([0.5, 0.0])), [2.0, 2.0])


def test_a_test_function_without_derivatives_is_registered_with_gradient_none():
    registry = build(("planes", function_plugin()))
    f = registry.functions["plane"]
    assert f.gradient is None and f.hessian is None


def test_hook_without_the_register_parameter_is_called():
    called = []

    @engine.hookimpl
    def bezsurf_test_functions():
        called.append(True)

    registry = build(("quiet", module("quiet", bezsurf_test_functions=bezsurf_test_functions)))
    assert called == [True]
    assert registry.plugins["quiet"].errors == []


# ----------------------------------------------------------------------------------------------
# plugin files


def test_plugin_file_is_loaded_with_its_version_and_path(plugin_file):
    path = plugin_file("planes", GOOD_FILE)
    registry = build(files=[path])
    info = registry.plugins["planes"]
    assert (info.status, info.version, info.path, info.origin) == ("loaded", "1.2.3", str(path), "--plugin")
    assert registry.owner("functions", "plane") == "planes"
    assert "planes" not in sys.modules  # imported under a private name, not as a top-level module
    assert str(path.parent) not in sys.path


def test_plugin_file_that_raises_on_import_is_a_problem_naming_the_file_and_line(plugin_file):
    bad = plugin_file("licensed", RAISES_ON_IMPORT)
    good = plugin_file("planes", GOOD_FILE)
    registry = build(files=[bad, good])
    assert registry.plugins["licensed"].status == "failed"
    [problem] = registry.plugins["licensed"].errors
    assert str(bad) in problem
    assert "RuntimeError: cannot reach the licence server (at licensed.py:4)" in problem
    assert "plane" in registry.functions and "franke" in registry.functions  # the rest still work
    assert not any(name.startswith("bezsurf_plugin_licensed") for name in sys.modules)


def test_plugin_file_with_a_syntax_error_is_a_problem(plugin_file):
    path = plugin_file("typo", "def f(:\n    pass\n")
    registry = build(files=[path])
    [problem] = registry.plugins["typo"].errors
    assert "failed to import: SyntaxError" in problem and "line 1" in problem


def test_missing_file_directory_and_non_python_file_are_problems_naming_them(tmp_path):
    text = tmp_path / "notes.txt"
    text.write_text("import os")
    registry = build(files=[tmp_path / "missing.py", tmp_path, text])
    problems = "\n".join(registry.problems)
    assert f"{tmp_path / 'missing.py'} (--plugin) does not exist" in problems
    assert f"{tmp_path} (--plugin) is a directory" in problems
    assert f"{text} (--plugin) is not a Python file (.py)" in problems


def test_the_same_file_named_twice_is_loaded_once(plugin_file):
    path = plugin_file("planes", GOOD_FILE)
    registry = build(files=[path, str(path)])
    assert registry.problems == []
    assert [info.name for info in registry.plugins.values() if info.path] == ["planes"]


def test_two_files_with_the_same_stem_both_load(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    first = tmp_path / "a" / "plugin.py"
    second = tmp_path / "b" / "plugin.py"
    first.write_text(textwrap.dedent(GOOD_FILE))
    second.write_text(textwrap.dedent(GOOD_FILE).replace('"plane"', '"plane2"'))
    registry = build(files=[first, second])
    assert registry.problems == []
    assert registry.owner("functions", "plane") == "plugin"
    assert registry.owner("functions", "plane2") == str(second)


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


def test_configure_only_warns_for_a_broken_file_from_the_environment(monkeypatch, plugin_file):
    monkeypatch.setenv(ENV_PLUGINS, str(plugin_file("licensed", RAISES_ON_IMPORT)))
    with pytest.warns(PluginWarning, match="licensed.py failed to import"):
        registry = configure([])
    assert registry.plugins["licensed"].status == "failed"
    assert "franke" in registry.functions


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
    assert not marker.exists()
    assert {info.origin for info in registry.plugins.values()} <= {"built-in", "entry point"}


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


def test_a_file_can_be_disabled_by_its_path(monkeypatch, plugin_file):
    path = plugin_file("planes", GOOD_FILE)
    monkeypatch.setenv(ENV_DISABLE, f"other,{path}")
    with pytest.warns(PluginWarning, match="names 'other', but no plugin has that name"):
        registry = configure([path])
    assert registry.plugins["planes"].status == "disabled"
    assert "plane" not in registry.functions


def test_a_file_that_exits_on_import_is_a_problem_not_an_exit(plugin_file):
    registry = build(files=[plugin_file("quitter", "raise SystemExit(3)\n")])
    assert "failed to import: SystemExit: 3" in registry.plugins["quitter"].errors[0]


def test_disabled_plugin_object(monkeypatch):
    registry = build(("planes", function_plugin()), disabled=["planes"])
    assert registry.plugins["planes"].status == "disabled"
    assert "plane" not in registry.functions


def test_built_ins_cannot_be_disabled(monkeypatch):
    monkeypatch.setenv(ENV_DISABLE, "plugins.estimators")
    with pytest.warns(PluginWarning, match="built-in plugin 'plugins.estimators' cannot be disabled"):
        registry = configure([])
    assert "cubic" in registry.estimators


# ----------------------------------------------------------------------------------------------
# misbehaving hooks


def test_hook_that_raises_is_a_problem_and_the_plugins_other_hooks_still_run():
    @engine.hookimpl
    def bezsurf_test_functions(register):
        register(engine.TestFunction(name="first", f=lambda x, y: x))
        raise KeyError("second")

    @engine.hookimpl
    def bezsurf_derivative_estimators(register):
        register(engine.DerivativeEstimator(name="flat", estimate=lambda t, z: (np.zeros((len(z), 2)), None)))

    plugin = module("half", bezsurf_test_functions=bezsurf_test_functions,
                    bezsurf_derivative_estimators=bezsurf_derivative_estimators)
    registry = build(("half", plugin), ("planes", function_plugin()))
    [problem] = registry.plugins["half"].errors
    assert problem.startswith("bezsurf_test_functions raised KeyError: 'second' (at test_registry.py:")
    assert registry.owner("functions", "first") == "half"  # registered before it raised
    assert registry.owner("estimators", "flat") == "half"
    assert registry.owner("functions", "plane") == "planes"
    assert "plugin 'half': bezsurf_test_functions raised KeyError" in registry.problems[0]


def test_problems_are_emitted_as_plugin_warnings():
    @engine.hookimpl
    def bezsurf_test_functions(register):
        raise RuntimeError("boom")

    with pytest.warns(PluginWarning, match="plugin 'boom': bezsurf_test_functions raised RuntimeError: boom"):
        build_registry([("boom", module("boom", bezsurf_test_functions=bezsurf_test_functions), "test")],
                       entry_points=False)


@pytest.mark.parametrize(
    "wrong, type_name",
    [({"name": "plane"}, "dict"), (lambda x, y: x, "function"),
     (engine.DerivativeEstimator(name="e", estimate=lambda t, z: None), "DerivativeEstimator")],
)
def test_registering_the_wrong_type_is_a_problem_and_the_next_object_still_registers(wrong, type_name):
    @engine.hookimpl
    def bezsurf_test_functions(register):
        register(wrong)
        register(engine.TestFunction(name="plane", f=lambda x, y: x))

    registry = build(("sloppy", module("sloppy", bezsurf_test_functions=bezsurf_test_functions)))
    assert registry.plugins["sloppy"].errors == [
        f"bezsurf_test_functions registered {type_name}, expected engine.TestFunction"
    ]
    assert registry.owner("functions", "plane") == "sloppy"
    assert "e" not in registry.estimators


def test_returning_objects_instead_of_registering_them_is_a_problem():
    @engine.hookimpl
    def bezsurf_test_functions(register):
        return [engine.TestFunction(name="plane", f=lambda x, y: x)]

    registry = build(("pytest_style", module("pytest_style", bezsurf_test_functions=bezsurf_test_functions)))
    [problem] = registry.plugins["pytest_style"].errors
    assert "returned list; the return value is ignored: call register(...)" in problem
    assert "plane" not in registry.functions


def test_a_name_that_exists_is_refused_naming_both_plugins():
    registry = build(("impostor", function_plugin("franke")), ("one", function_plugin("plane")),
                     ("two", function_plugin("plane", f=lambda x, y: 0 * x)))
    assert registry.plugins["impostor"].errors == [
        "function 'franke' is already registered by plugin 'plugins.functions'; "
        "the second registration (by 'impostor') is ignored"
    ]
    assert registry.owner("functions", "franke") == "plugins.functions"
    assert registry.owner("functions", "plane") == "one"
    assert "already registered by plugin 'one'" in registry.plugins["two"].errors[0]
    np.testing.assert_array_equal(registry.functions["plane"](np.ones(2), np.ones(2)), [3.0, 3.0])


def test_tryfirst_does_not_let_a_plugin_take_a_built_in_name():
    @engine.hookimpl(tryfirst=True)
    def bezsurf_test_functions(register):
        register(engine.TestFunction(name="franke", f=lambda x, y: 0 * x))

    registry = build(("pushy", module("pushy", bezsurf_test_functions=bezsurf_test_functions)))
    assert registry.owner("functions", "franke") == "plugins.functions"
    assert "already registered by plugin 'plugins.functions'" in registry.plugins["pushy"].errors[0]


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"name": "two words"}, "name 'two words' must not contain whitespace or commas"),
        ({"name": "a,b"}, "name 'a,b' must not contain whitespace or commas"),
        ({"name": ""}, "without a name"),
        ({"name": "nf", "f": 3}, "'nf': f must be callable, got int"),
        ({"name": "ng", "gradient": "x"}, "'ng': gradient must be callable or None, got str"),
        ({"name": "nd", "domain": (1, 0, 0, 1)}, "'nd': domain (1, 0, 0, 1) is not a finite box"),
    ],
)
def test_invalid_registrations_are_refused_with_the_reason(kwargs, message):
    kwargs = {"f": lambda x, y: x, **kwargs}
    registry = build(("bad", function_plugin(**kwargs)))
    [problem] = registry.plugins["bad"].errors
    assert message in problem and problem.endswith("not registered")


def test_a_hook_with_a_wrong_signature_is_refused_and_none_of_its_hooks_is_used():
    @engine.hookimpl
    def bezsurf_derivative_estimators(register):
        register(engine.DerivativeEstimator(name="flat", estimate=lambda t, z: None))

    @engine.hookimpl
    def bezsurf_test_functions(reg):
        pass

    plugin = module("wrong", bezsurf_derivative_estimators=bezsurf_derivative_estimators,
                    bezsurf_test_functions=bezsurf_test_functions)
    registry = build(("wrong", plugin))
    assert registry.plugins["wrong"].status == "failed"
    assert "cannot be registered" in registry.plugins["wrong"].errors[0]
    assert "reg" in registry.plugins["wrong"].errors[0]
    assert "flat" not in registry.estimators


def test_misspelt_and_undecorated_hooks_are_reported():
    @engine.hookimpl
    def bezsurf_test_function(register):
        pass

    def bezsurf_patch_schemes(register):
        pass

    plugin = module("typos", bezsurf_test_function=bezsurf_test_function, bezsurf_patch_schemes=bezsurf_patch_schemes)
    registry = build(("typos", plugin))
    assert sorted(registry.plugins["typos"].errors) == [
        "bezsurf_patch_schemes is not decorated with @engine.hookimpl; it is never called",
        "bezsurf_test_function is not a bezsurf hook (did you mean bezsurf_test_functions?); it is never called",
    ]


def test_a_plugin_with_no_hooks_is_reported():
    registry = build(("empty", module("empty", helper=lambda: None)))
    assert registry.plugins["empty"].errors == [
        "implements no bezsurf hooks (bezsurf_test_functions, bezsurf_derivative_estimators, bezsurf_patch_schemes)"
    ]


def test_unknown_name_lookup_mentions_the_broken_plugin():
    @engine.hookimpl
    def bezsurf_derivative_estimators(register):
        register(engine.DerivativeEstimator(name="two words", estimate=lambda t, z: None))

    registry = build(("spaced", module("spaced", bezsurf_derivative_estimators=bezsurf_derivative_estimators)))
    with pytest.raises(ValueError, match=r"unknown estimator 'two words' \(plugin 'spaced': .*\); available: "):
        registry.get("estimators", "two words")


# ----------------------------------------------------------------------------------------------
# misbehaving results: test functions, estimators, schemes


def test_test_function_returning_the_wrong_shape_names_the_plugin():
    registry = build(("consts", function_plugin("const", f=lambda x, y: 1.0)))
    f = registry.functions["const"]
    with pytest.raises(PluginError, match=r"plugin 'consts': test function 'const' returned values of shape \(\) "
                                          r"for inputs of shape \(4,\)"):
        f(np.zeros(4), np.zeros(4))


@pytest.mark.parametrize(
    "gradient, message",
    [
        (lambda x, y: np.column_stack([x, y]), r"returned an array of shape \(3, 2\); expected a tuple \(fx, fy\)"),
        (lambda x, y: (x, 2.0), r"returned fy of shape \(\) for inputs of shape \(3,\)"),
        (lambda x, y: (x,), r"returned a tuple of length 1; expected a tuple \(fx, fy\)"),
    ],
)
def test_test_function_gradient_of_the_wrong_shape_names_the_plugin(gradient, message):
    registry = build(("grads", function_plugin("g", gradient=gradient)))
    with pytest.raises(PluginError, match=r"plugin 'grads': test function 'g' \(gradient\) " + message):
        registry.functions["g"].gradient(np.zeros(3), np.zeros(3))


def test_test_function_hessian_of_the_wrong_shape_names_the_plugin():
    registry = build(("hess", function_plugin("h", hessian=lambda x, y: (x, x))))
    with pytest.raises(PluginError, match=r"plugin 'hess': test function 'h' \(hessian\) returned a tuple of length 2"):
        registry.functions["h"].hessian(np.zeros(3), np.zeros(3))


def test_test_function_that_raises_names_the_plugin():
    registry = build(("div", function_plugin("div", f=lambda x, y: 1 // 0)))
    with pytest.raises(PluginError, match=r"plugin 'div': test function 'div' raised ZeroDivisionError"):
        registry.functions["div"](np.zeros(2), np.zeros(2))


def test_well_behaved_plugin_function_values_and_derivatives_pass_through():
    registry = build(("grads", function_plugin("g", f=lambda x, y: x * y,
                                                    gradient=lambda x, y: (y, x),
                                                    hessian=lambda x, y: (0 * x, 1 + 0 * x, 0 * x))))
    f = registry.functions["g"]
    x, y = np.array([[1.0, 2.0]]), np.array([[3.0, 4.0]])
    np.testing.assert_array_equal(f(x, y), [[3.0, 8.0]])
    gx, gy = f.gradient(x, y)
    np.testing.assert_array_equal(gy, x)
    assert [h.shape for h in f.hessian(x, y)] == [(1, 2)] * 3


def _sites():
    x, y = engine.datasets.halton(40)
    return x, y, np.sin(3 * x) + y**2


@pytest.mark.parametrize(
    "estimate, error, message",
    [
        (lambda t, z: (np.zeros(3), None), PluginError,
         r"plugin 'wobbly': estimator 'wobbly' returned gradients of shape \(3,\); expected \(40, 2\)"),
        (lambda t, z: (np.full((len(z), 2), np.nan), None), PluginError,
         r"plugin 'wobbly': estimator 'wobbly' returned 80 non-finite gradients value\(s\) \(NaN or inf\)"),
        (lambda t, z: (np.zeros((len(z), 2)), np.zeros((len(z), 2))), PluginError,
         r"estimator 'wobbly' returned hessians of shape \(40, 2\); expected \(40, 3\)"),
        (lambda t, z: np.zeros((len(z), 2)), PluginError,
         r"estimator 'wobbly' returned an array of shape \(40, 2\); expected a pair"),
        (lambda t, z: {}["key"], PluginError, r"plugin 'wobbly': estimator 'wobbly' raised KeyError: 'key'"),
        (lambda t, z: int("many"), ValueError, r"plugin 'wobbly': estimator 'wobbly': invalid literal"),
    ],
    ids=["wrong-shape", "nan", "hessian-shape", "not-a-pair", "raises", "rejects-input"],
)
def test_misbehaving_estimator_fails_reconstruct_naming_the_plugin(estimate, error, message):
    set_default_registry(build(("wobbly", estimator_plugin("wobbly", estimate))))
    x, y, z = _sites()
    with pytest.raises(error, match=message):
        engine.reconstruct(x, y, z, estimator="wobbly")
    # the other estimators are unaffected
    assert engine.reconstruct(x, y, z, estimator="cubic").residual() < 1e-9


def test_plugin_estimator_cannot_modify_the_callers_values():
    def in_place(triangulation, z):
        z[0] = 99.0
        return np.zeros((len(z), 2)), None

    registry = build(("vandal", estimator_plugin("vandal", in_place)))
    z = np.arange(5.0)
    with pytest.raises(ValueError, match="plugin 'vandal': estimator 'vandal': .*read-only"):
        registry.estimators["vandal"].estimate(None, z)
    assert z[0] == 0.0


def test_misbehaving_scheme_fails_evaluation_naming_the_plugin():
    base = build().schemes["bezier-c1"]

    def evaluate(net, triangulation, simplex, bary):
        values, gradients = base.evaluate(net, triangulation, simplex, bary)
        return values, gradients[:, 0]  # gradients of shape (m,) instead of (m, 2)

    @engine.hookimpl
    def bezsurf_patch_schemes(register):
        register(engine.PatchScheme(name="flaky", build=base.build, evaluate=evaluate))

    set_default_registry(build(("flaky", module("flaky", bezsurf_patch_schemes=bezsurf_patch_schemes))))
    x, y, z = _sites()
    surf = engine.reconstruct(x, y, z, scheme="flaky")
    with pytest.raises(PluginError, match=r"plugin 'flaky': scheme 'flaky' returned gradients of shape \(2,\); "
                                          r"expected \(2, 2\)"):
        surf(np.array([0.4, 0.5]), np.array([0.5, 0.5]))


def test_scheme_build_that_raises_names_the_plugin():
    @engine.hookimpl
    def bezsurf_patch_schemes(register):
        register(engine.PatchScheme(name="nobuild", build=lambda t, z, g: 1 / 0, evaluate=lambda *a: None))

    set_default_registry(build(("nobuild", module("nobuild", bezsurf_patch_schemes=bezsurf_patch_schemes))))
    x, y, z = _sites()
    with pytest.raises(PluginError, match=r"plugin 'nobuild': scheme 'nobuild' \(build\) raised ZeroDivisionError"):
        engine.reconstruct(x, y, z, scheme="nobuild")


# ----------------------------------------------------------------------------------------------
# plugin_checks used directly (the engine's own call sites)


def test_check_estimate_result_accepts_a_good_result_and_converts_to_float():
    g, h = plugin_checks.check_estimate_result("e", "p", ([[1, 2], [3, 4]], None), 2)
    assert g.dtype == float and g.shape == (2, 2) and h is None


def test_check_estimate_result_points_at_the_first_bad_site():
    g = np.zeros((5, 2))
    g[3, 1] = np.inf
    with pytest.raises(PluginError, match=r"1 non-finite gradients value\(s\) \(NaN or inf\), first at index 3"):
        plugin_checks.check_estimate_result("e", "p", (g, None), 5)


def test_checked_estimate_works_for_objects_outside_the_registry():
    estimator = engine.DerivativeEstimator(name="half", estimate=lambda t, z: (np.zeros((len(z) // 2, 2)), None))
    with pytest.raises(PluginError, match=r"^estimator 'half' returned gradients of shape \(2, 2\); expected \(4, 2\)$"):
        plugin_checks.checked_estimate(estimator, None, None, np.zeros(4))


def test_check_scheme_result_rejects_nan_values():
    with pytest.raises(PluginError, match=r"plugin 'p': scheme 's' returned 1 non-finite values"):
        plugin_checks.check_scheme_result("s", "p", (np.array([0.0, np.nan]), np.zeros((2, 2))), 2)


def test_checked_evaluate_and_build_name_the_plugin():
    scheme = engine.PatchScheme(name="s", build=lambda t, z, g: z.sum(), evaluate=lambda n, t, s, b: (s, s))
    assert plugin_checks.checked_build(scheme, "p", None, np.ones(3), np.zeros((3, 2))) == 3.0
    with pytest.raises(PluginError, match=r"plugin 'p': scheme 's' returned gradients of shape \(2,\)"):
        plugin_checks.checked_evaluate(scheme, "p", None, None, np.array([0, 1]), np.zeros((2, 3)))


def test_built_in_objects_are_stored_as_registered_and_external_ones_guarded():
    import plugins.functions

    registry = build(("planes", function_plugin()))
    builtin = [obj for value in vars(plugins.functions).values() if isinstance(value, tuple)
               for obj in value if isinstance(obj, engine.TestFunction)]
    assert any(obj is registry.functions["franke"] for obj in builtin)
    assert isinstance(registry.functions["plane"].f, plugin_checks.Guarded)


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
def test_every_hookspec_has_a_docstring_and_a_registry_kind(hook):
    assert inspect.getdoc(getattr(hooks, hook)), f"{hook} has no docstring"
    assert hook in HOOK_KINDS, f"{hook} is a hookspec the registry never calls"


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
    assert engine.reconstruct(x, y, z, scheme="linear").residual() < 1e-12
