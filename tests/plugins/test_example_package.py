"""The example plugin package examples/bezsurf-peaks, found through its entry point and used end
to end; and entry-point discovery in general (blocking, broken entry points).

Installing with pip needs a build backend and often the network; instead each test puts a
distribution on ``sys.path`` the way an install leaves it: a ``.dist-info`` directory whose
``entry_points.txt`` is generated from the package's own ``pyproject.toml``, next to its source.
``importlib.metadata`` finds it exactly as it finds an installed package.
"""

from __future__ import annotations

import json
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

import engine
from engine.registry import ENV_DISABLE, PluginWarning, build_registry, configure, set_default_registry

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "bezsurf-peaks"
PYPROJECT = tomllib.loads((EXAMPLE / "pyproject.toml").read_text())


@pytest.fixture(autouse=True)
def forget_modules():
    before = set(sys.modules)
    try:
        yield
    finally:
        for name in set(sys.modules) - before:  # forget the example's and the fakes' modules
            if name.startswith(("bezsurf_peaks", "broken_ep")):  # broken_ep, broken_ep_signature
                del sys.modules[name]


def install_distribution(site: Path, name: str, version: str, entry_points: dict[str, str]) -> None:
    """Leave ``site/<name>-<version>.dist-info`` as pip would (metadata and entry points only)."""
    info = site / f"{name.replace('-', '_')}-{version}.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n")
    lines = "".join(f"{key} = {value}\n" for key, value in entry_points.items())
    (info / "entry_points.txt").write_text(f"[bezsurf]\n{lines}")


@pytest.fixture
def installed_example(tmp_path, monkeypatch):
    """bezsurf-peaks 'installed': its dist-info on sys.path, its package importable."""
    project = PYPROJECT["project"]
    install_distribution(tmp_path / "site", project["name"], project["version"],
                         project["entry-points"]["bezsurf"])
    monkeypatch.syspath_prepend(str(EXAMPLE / "src"))
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    return tmp_path / "site"


def quiet_build(**kwargs):
    return build_registry(warn=False, **kwargs)


# ----------------------------------------------------------------------------------------------
# the package itself


def test_pyproject_declares_the_bezsurf_entry_point_and_matches_the_module_version(monkeypatch):
    monkeypatch.syspath_prepend(str(EXAMPLE / "src"))
    import bezsurf_peaks

    assert PYPROJECT["project"]["entry-points"]["bezsurf"] == {"peaks": "bezsurf_peaks"}
    assert PYPROJECT["project"]["version"] == bezsurf_peaks.__version__
    assert PYPROJECT["tool"]["setuptools"]["packages"]["find"]["where"] == ["src"]


def test_entry_point_is_discovered_with_distribution_and_version(installed_example):
    registry = quiet_build()
    info = registry.plugins["peaks"]
    assert (info.status, info.origin, info.distribution, info.version) == ("loaded", "entry point", "bezsurf-peaks", "0.1.0")
    assert info.source == "entry point bezsurf_peaks (bezsurf-peaks)"
    assert info.registered == {"functions": ["peaks"], "estimators": ["linear-lsq"]}
    assert info.errors == []
    assert registry.owner("functions", "peaks") == "peaks"
    assert registry.owner("estimators", "linear-lsq") == "peaks"


def test_peaks_matches_matlab_and_its_derivatives_match_finite_differences(installed_example):
    f = quiet_build().functions["peaks"]
    # P(0, 0) = 3/e - 1/(3e) at the centre of the square; MATLAB's maximum 8.1062 near (u, v) = (0, 1.58)
    assert f(0.5, 0.5) == pytest.approx(3 / np.e - 1 / (3 * np.e), rel=1e-14)
    xs = np.linspace(0, 1, 601)
    assert f(xs[:, None], xs[None, :]).max() == pytest.approx(8.1062, abs=2e-3)
    rng = np.random.default_rng(4)
    x, y = rng.random((2, 200))
    h = 1e-5
    fx, fy = f.gradient(x, y)
    np.testing.assert_allclose(fx, (f(x + h, y) - f(x - h, y)) / (2 * h), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(fy, (f(x, y + h) - f(x, y - h)) / (2 * h), rtol=1e-6, atol=1e-6)
    fxx, fxy, fyy = f.hessian(x, y)
    gx_plus, gy_plus = f.gradient(x + h, y)
    gx_minus, gy_minus = f.gradient(x - h, y)
    np.testing.assert_allclose(fxx, (gx_plus - gx_minus) / (2 * h), rtol=1e-5, atol=1e-4)
    np.testing.assert_allclose(fxy, (gy_plus - gy_minus) / (2 * h), rtol=1e-5, atol=1e-4)
    np.testing.assert_allclose(fyy, (f.gradient(x, y + h)[1] - f.gradient(x, y - h)[1]) / (2 * h), rtol=1e-5, atol=1e-4)


def test_linear_lsq_is_exact_for_planes_and_gives_no_hessians(installed_example):
    set_default_registry(quiet_build())
    x, y = engine.datasets.halton(150)
    x, y = 1000 + 40 * x, -5 + 3 * y  # not in unit coordinates: the engine converts
    surf = engine.reconstruct(x, y, 0.5 * x - 2 * y, estimator="linear-lsq")
    assert surf.estimator == "linear-lsq"
    assert surf.hessians is None
    np.testing.assert_allclose(surf.gradients, np.tile([0.5, -2.0], (150, 1)), atol=1e-9)
    xq, yq = np.array([1010.0, 1020.0]), np.array([-4.0, -3.5])
    np.testing.assert_allclose(surf(xq, yq), 0.5 * xq - 2 * yq, atol=1e-8)


def test_peaks_reconstructs_end_to_end_and_exact_gradients_are_better(installed_example):
    set_default_registry(quiet_build())
    f = engine.functions()["peaks"]
    x, y = engine.datasets.halton(400)
    z = f(x, y)
    plane_fit = engine.reconstruct(x, y, z, estimator="linear-lsq")
    exact = engine.reconstruct(x, y, z, gradients=f.gradient(x, y))
    assert plane_fit.residual() < 1e-9
    e_fit, e_exact = engine.errors(plane_fit, f).max_error, engine.errors(exact, f).max_error
    assert e_exact < e_fit < 0.25 * np.ptp(z)  # a sensible surface, and exact derivatives help


# ----------------------------------------------------------------------------------------------
# entry points: blocking and breakage


def test_entry_point_is_blocked_by_name_or_distribution_before_import(installed_example, monkeypatch):
    for name in ("peaks", "bezsurf-peaks", "Bezsurf_Peaks"):
        monkeypatch.setenv(ENV_DISABLE, name)
        registry = configure([])
        assert registry.plugins["peaks"].status == "disabled"
        assert "peaks" not in registry.functions and "linear-lsq" not in registry.estimators
        assert "bezsurf_peaks" not in sys.modules
        assert registry.problems == []


def test_broken_entry_point_is_a_problem_and_blocking_it_skips_the_import(tmp_path, monkeypatch, installed_example):
    marker = tmp_path / "imported"
    (tmp_path / "code").mkdir()
    (tmp_path / "code" / "broken_ep.py").write_text(f"open({str(marker)!r}, 'w').close()\nimport nonexistent_dependency\n")
    install_distribution(tmp_path / "site2", "bezsurf-broken", "2.0", {"broken": "broken_ep"})
    monkeypatch.syspath_prepend(str(tmp_path / "code"))
    monkeypatch.syspath_prepend(str(tmp_path / "site2"))

    registry = configure([])
    with pytest.warns(PluginWarning, match="plugin 'broken': failed to load entry point broken_ep: "
                                           "ModuleNotFoundError: No module named 'nonexistent_dependency'"):
        assert registry.plugins["broken"].status == "failed"
    assert registry.plugins["broken"].version == "2.0"
    assert "peaks" in registry.functions  # the other entry point still works
    marker.unlink()

    monkeypatch.setenv(ENV_DISABLE, "bezsurf-broken")
    registry = configure([])
    assert registry.plugins["broken"].status == "disabled"
    assert not marker.exists()


def test_an_entry_point_with_a_wrong_hook_signature_is_refused_and_none_of_its_hooks_is_used(tmp_path, monkeypatch):
    (tmp_path / "code").mkdir()
    (tmp_path / "code" / "broken_ep_signature.py").write_text(
        "import engine\n\n"
        "@engine.hookimpl\ndef bezsurf_derivative_estimators(register):\n"
        "    register(engine.DerivativeEstimator(name='flat', estimate=lambda t, z: None))\n\n"
        "@engine.hookimpl\ndef bezsurf_test_functions(reg):\n    pass\n")
    install_distribution(tmp_path / "site", "bezsurf-wrong", "1.0", {"wrong": "broken_ep_signature"})
    monkeypatch.syspath_prepend(str(tmp_path / "code"))
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    registry = quiet_build()
    info = registry.plugins["wrong"]
    assert info.status == "failed" and info.hooks == []
    [problem] = info.errors
    assert problem.startswith("failed to load entry point broken_ep_signature: PluginValidationError: ")
    assert "'reg'" in problem  # pluggy's sentence names the parameter the hookspec does not have
    assert "; hookimpl definition: bezsurf_test_functions(reg); " in problem and "\\x0a" not in problem
    assert "flat" not in registry.estimators


def test_an_entry_point_name_taken_by_another_distribution_is_not_loaded(tmp_path, monkeypatch, installed_example):
    install_distribution(tmp_path / "site2", "other-peaks", "9.9", {"peaks": "bezsurf_peaks.peaks"})
    monkeypatch.setattr(sys, "path", [*sys.path, str(tmp_path / "site2")])  # found after bezsurf-peaks
    registry = quiet_build()
    plugins = {name: info for name, info in registry.plugins.items() if info.origin == "entry point"}
    assert len(plugins) == 2
    second = next(info for info in plugins.values() if info.status == "failed")
    assert "plugin name 'peaks' is already taken by entry point" in second.errors[0]
    assert registry.owner("functions", "peaks") == "peaks"


def test_plugins_command_lists_the_installed_example(installed_example, capsys, monkeypatch):
    from tui.cli import main as cli

    monkeypatch.setattr(cli, "COMMAND_MODULES", ("tui.cli.plugins_command",))
    assert cli.main(["plugins", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    [peaks] = [p for p in data["plugins"] if p["name"] == "peaks"]
    assert peaks["version"] == "0.1.0" and peaks["distribution"] == "bezsurf-peaks"
    assert peaks["hooks"] == ["bezsurf_test_functions", "bezsurf_derivative_estimators"]
    assert peaks["registered"] == {"functions": ["peaks"], "estimators": ["linear-lsq"]}


def test_the_example_packages_own_tests_pass(installed_example):
    import importlib.util

    path = EXAMPLE / "tests" / "test_bezsurf_peaks.py"
    spec = importlib.util.spec_from_file_location("bezsurf_peaks_own_tests", path)
    tests = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tests)
    names = [name for name in vars(tests) if name.startswith("test_")]
    assert len(names) == 3
    for name in names:
        getattr(tests, name)()
