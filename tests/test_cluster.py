"""The commands on a Dask cluster (``--scheduler``): the same answer as in this process.

A real ``LocalCluster`` of worker processes runs the robot runs of ``validate`` and
``simulate --robot``, the δ chunks of ``region`` and the sign-off's robot checks; their JSON
(and every report file) equals the in-process run's (the ``compute`` block, which says where
they ran, aside). Refusals come before any work: nothing at the address, no
``distributed`` installed, a worker of another toolbox version.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from hiac_design.cli import main

ROOT = Path(__file__).resolve().parents[1]
distributed = pytest.importorskip("distributed")


def _json(argv, capsys):
    code = main([*argv, "--json", "--quiet"])
    out, err = capsys.readouterr()
    assert code in (0, 1), err
    return code, json.loads(out)


@pytest.fixture(scope="module")
def scheduler():
    """Two worker processes, one thread each (the toolbox's own robot runs in each)."""
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        yield cluster.scheduler_address


@pytest.mark.parametrize("argv", [
    ["validate", str(ROOT / "examples" / "two_link.toml"), "--robot", "two-link"],
    ["simulate", "--robot", "two-link", "--alpha", "0.5"],
    ["region", "--model", "implementation", "--alpha", "0:1:11", "--delta", "0.002:0.02:10"],
    ["region", "--model", "nominal", "--alpha", "0:1:11", "--delta", "0.002:0.02:10"],
])
def test_a_cluster_gives_the_in_process_answer(argv, scheduler, capsys):
    here_code, here = _json(argv, capsys)
    there_code, there = _json([*argv, "--scheduler", scheduler, "--chunk-size", "3"], capsys)
    assert there["compute"]["scheduler"] == scheduler and there["compute"]["workers"] == 2
    assert here["compute"]["scheduler"] is None
    here.pop("compute")
    there.pop("compute")
    assert there_code == here_code
    assert there == here


def test_nothing_at_the_address_is_refused_in_seconds(capsys):
    t0 = time.perf_counter()
    code = main(["validate", "--robot", "two-link", "--scheduler", "tcp://127.0.0.1:1"])
    err = capsys.readouterr().err
    assert code == 2
    assert "error: --scheduler: no Dask scheduler reached at tcp://127.0.0.1:1" in err
    assert err.count("\n") == 1 and time.perf_counter() - t0 < 10


def test_without_distributed_the_extra_is_named(monkeypatch, capsys):
    import sys

    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed fails
    code = main(["simulate", "--robot", "two-link", "--scheduler", "local"])
    err = capsys.readouterr().err
    assert code == 2 and "pip install 'hiac-design[cluster]'" in err and "--scheduler" in err


def test_a_worker_of_another_version_is_refused_by_name():
    """The versions are compared before any work: a worker that reports another toolbox
    version, or no Pinocchio for a robot command, is named."""
    from hiac_design import __version__
    from hiac_design.compute import _check_workers
    from hiac_design.exceptions import ParameterError

    class Client:  # what client.run returns: worker address -> the function's result
        def __init__(self, libs):
            self.libs = libs

        def run(self, fn):
            return self.libs

    good = {"hiac_design": __version__, "pinocchio": "3.0", "mujoco": "3.1"}
    assert _check_workers(Client({"tcp://a:1": good, "tcp://b:2": good}), robot=True) == 2
    old = {**good, "hiac_design": "0.0.1"}
    with pytest.raises(ParameterError, match=r"worker tcp://b:2 runs hiac-design 0\.0\.1"):
        _check_workers(Client({"tcp://a:1": good, "tcp://b:2": old}), robot=True)
    bare = {**good, "pinocchio": None}
    with pytest.raises(ParameterError, match="worker tcp://a:1 has no Pinocchio"):
        _check_workers(Client({"tcp://a:1": bare}), robot=True)
    with pytest.raises(ParameterError, match="no workers"):
        _check_workers(Client({}), robot=True)


def test_the_worker_check_reads_the_real_workers(scheduler):
    """On the real cluster every worker reports this version and Pinocchio."""
    from hiac_design.compute import _check_workers

    with distributed.Client(scheduler, set_as_default=False) as client:
        assert _check_workers(client, robot=True) == 2


def test_a_signoff_on_the_cluster_writes_the_same_report(scheduler, tmp_path, capsys):
    """The sign-off of the two-link arm over two poses: its robot checks (the period maps of
    every pose, one task each; the validation and approach runs in chunks) on the cluster.
    Every file of the report is byte-identical to the in-process one, report.json's
    ``compute`` block aside (where it ran)."""
    cfg = tmp_path / "arm.toml"
    cfg.write_text('[adaptation]\nz0 = 0.1\n\n[cost]\nhorizon = 1.0\n\n[robot]\n'
                   'kind = "two-link"\nstart = [-0.9, 0.5]\n'
                   'poses = [[-0.9, 0.5], [-0.85, 0.5]]\n')
    outs = []
    for extra in ([], ["--scheduler", scheduler]):
        out = tmp_path / ("here" if not extra else "there")
        code = main(["signoff", str(cfg), "-o", str(out), "--quiet", *extra])
        capsys.readouterr()
        assert code in (0, 1)
        outs.append(out)
    here, there = outs
    names = sorted(p.name for p in here.iterdir())
    assert names == sorted(p.name for p in there.iterdir()) and "robot_response.png" in names
    for name in names:
        a, b = (here / name).read_bytes(), (there / name).read_bytes()
        if name == "report.json":
            ja, jb = json.loads(a), json.loads(b)
            assert ja.pop("compute") is None  # run here: no wall time, deterministic
            assert jb.pop("compute")["scheduler"] == scheduler
            assert ja == jb
        else:
            assert a == b, name
