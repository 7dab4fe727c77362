"""``dem --scheduler`` prints the dashboard link only when the scheduler serves a dashboard there:
distributed reports its HTTP server's port as the dashboard's even when the scheduler runs
without one (``dask scheduler --no-dashboard``), and the link printed was a 404."""

from __future__ import annotations

import re
import urllib.error
import urllib.request

import pytest

from tui.cli.main import main

distributed = pytest.importorskip("distributed")


def run_dem(tmp_path, address, capsys) -> str:
    code = main(["dem", "--data", "halton:100", "--function", "franke", "--cell", "0.1",
                 "--out", str(tmp_path / "dem.npy"), "--scheduler", address])
    err = capsys.readouterr().err
    assert code == 0, err
    return err


def status(link: str) -> int:
    opener = urllib.request.build_opener(urllib.request.ProxyHandler({}))
    try:
        with opener.open(link, timeout=5) as page:
            return page.status
    except urllib.error.HTTPError as exc:
        return exc.code


def test_a_scheduler_without_a_dashboard_gets_no_link(tmp_path, capsys):
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, silence_logs=50,
                                  scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"}) as cluster:
        with distributed.Client(cluster.scheduler_address) as client:
            reported = client.dashboard_link  # what was printed before: a page that is not there
        assert status(reported) == 404
        err = run_dem(tmp_path, cluster.scheduler_address, capsys)
    assert "no dashboard (the scheduler runs without one)" in err
    assert reported not in err and "/status" not in err


def test_a_scheduler_with_a_dashboard_gets_its_link(tmp_path, capsys):
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, silence_logs=50,
                                  dashboard_address="127.0.0.1:0") as cluster:
        err = run_dem(tmp_path, cluster.scheduler_address, capsys)
    link = re.search(r"dashboard (http://\S+)", err)
    assert link, err
    assert link.group(1).endswith("/status")
