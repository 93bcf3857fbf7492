"""The commands on a Dask cluster (``--scheduler``): the same answer as in this process.

A real ``LocalCluster`` of worker processes runs the robot runs of ``validate`` and
``simulate --robot``, the δ chunks of ``region``, the environments of ``duty-map``, the coarse
start of ``tune`` and the sign-off's checks; their JSON (and every report file) equals the
in-process run's (the ``compute`` block, which says where they ran, aside). A worker killed
mid-run is retried and counted; Ctrl-C cancels and keeps the old report. Refusals come
before any work: nothing at the address, no ``distributed`` installed, a worker of another
toolbox version.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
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
    # validate on the arm is the worker-kill test's (its JSON against the in-process one)
    ["validate", str(ROOT / "examples" / "panda.toml")],  # the URDF robot, rebuilt there
    ["simulate", "--robot", "two-link", "--alpha", "0.5"],
    ["region", "--model", "implementation", "--alpha", "0:1:11", "--delta", "0.002:0.02:10"],
    ["region", "--model", "nominal", "--alpha", "0:1:11", "--delta", "0.002:0.02:10"],
    ["duty-map"],  # 161 environments: chunks of whole evaluator groups (12 each)
    ["tune", "--coarse", "3", "--design-points", "2", "--check-points", "4"],
])
def test_a_cluster_gives_the_in_process_answer(argv, scheduler, capsys):
    here_code, here = _json(argv, capsys)
    there_code, there = _json([*argv, "--scheduler", scheduler, "--chunk-size", "3"], capsys)
    assert there["compute"]["scheduler"] == scheduler and there["compute"]["workers"] == 2
    assert there["compute"]["chunks"] >= 1 and there["compute"]["retried"] == 0
    assert here["compute"] is None or here["compute"]["scheduler"] is None
    here.pop("compute")
    there.pop("compute")
    assert there_code == here_code
    assert there == here
    if argv[0] == "validate":  # the Panda: its verdicts agree, its ρ does not (0.48 off)
        from hiac_design.robots.validate import RHO_RTOL

        assert here["agree"] and not here["rho_agree"]
        e = here["environments"][0]
        worst = float(np.nanmax(np.abs(e["spectral_radius_relative_difference"])))
        assert worst > RHO_RTOL and f"+{worst:.3g}" in here["rho_outliers"][0]


def test_nothing_at_the_address_is_refused_before_the_work(monkeypatch, capsys):
    """No scheduler at the address: exit 2 naming --scheduler within the probe's budget,
    before any robot sample (checked by what ran, not by a clock)."""
    from hiac_design.compute import PROBE_TIMEOUT
    from hiac_design.robots import loop

    def trip(*_a, **_k):
        raise AssertionError("a robot run started before the scheduler was reached")

    monkeypatch.setattr(loop, "_terms", trip)
    code = main(["validate", "--robot", "two-link", "--scheduler", "tcp://127.0.0.1:1"])
    err = capsys.readouterr().err
    assert code == 2
    assert "error: --scheduler: no Dask scheduler at tcp://127.0.0.1:1" in err
    assert f"within {PROBE_TIMEOUT:g} s" in err and err.count("\n") == 1


def test_without_distributed_the_extra_is_named(monkeypatch, capsys):
    import sys

    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed fails
    code = main(["simulate", "--robot", "two-link", "--scheduler", "local"])
    err = capsys.readouterr().err
    # the packages the installed metadata declares for the extra (any index serves them), and
    # the checkout's form — never 'hiac-design[cluster]', which no index has
    import importlib.metadata
    req = next(r.split(";")[0].strip() for r in importlib.metadata.requires("hiac-design")
               if 'extra == "cluster"' in r)
    assert code == 2 and f"pip install '{req}'" in err and "--scheduler" in err
    assert "pip install -e '.[cluster]'" in err and "hiac-design[" not in err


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

    class Broken(Client):  # a worker whose preload keeps the toolbox out: its error, remote
        def run(self, fn):
            raise ModuleNotFoundError("No module named 'hiac_design'")

    with pytest.raises(ParameterError, match=r"a worker could not import the toolbox "
                                              r"\(ModuleNotFoundError: No module named"):
        _check_workers(Broken({}), robot=True)


def test_the_worker_check_reads_the_real_workers(scheduler):
    """On the real cluster every worker reports this version and Pinocchio."""
    from hiac_design.compute import _check_workers

    with distributed.Client(scheduler, set_as_default=False) as client:
        assert _check_workers(client, robot=True) == 2


def test_the_pandas_signoff_on_the_cluster_writes_the_same_report(scheduler, tmp_path, capsys,
                                                                  panda_signoff):
    """``signoff examples/panda.toml``: its linear checks (the box's certificates, one task per
    corner) and, all at once, the robot's validation (one task), its response and approach
    runs and its period maps of every pose (one task each) on the cluster. Every file of the
    report is byte-identical to the in-process one (the run's, conftest ``panda_signoff``),
    report.json's ``compute`` block aside (where it ran)."""
    code_here, here, _ = panda_signoff
    there = tmp_path / "there"
    code = main(["signoff", str(ROOT / "examples" / "panda.toml"), "-o", str(there),
                 "--quiet", "--scheduler", scheduler])
    capsys.readouterr()
    assert code == code_here and code in (0, 1)
    names = sorted(p.name for p in here.iterdir())
    assert names == sorted(p.name for p in there.iterdir()) and "robot_response.png" in names
    for name in names:
        a, b = (here / name).read_bytes(), (there / name).read_bytes()
        if name == "report.json":
            ja, jb = json.loads(a), json.loads(b)
            assert ja.pop("compute") is None  # run here: no wall time, deterministic
            c = jb.pop("compute")
            assert c["scheduler"] == scheduler and c["chunks"] >= 8 and c["retried"] == 0
            assert ja == jb
            from .conftest import assert_headlines_match

            assert_headlines_match(ja)  # the Panda's headlines against its checks
        else:
            assert a == b, name


def test_the_compute_section_runs_there_and_the_flag_wins(scheduler, tmp_path, capsys):
    """``[compute] scheduler`` sends the cells to the cluster; ``--scheduler none`` runs them
    here all the same; a bad key is refused naming it."""
    cfg = tmp_path / "c.toml"
    cfg.write_text(f'[compute]\nscheduler = "{scheduler}"\nchunk_size = 24\n')
    _, there = _json(["duty-map", str(cfg)], capsys)
    assert there["compute"]["scheduler"] == scheduler and there["compute"]["chunk_size"] == 24
    assert there["compute"]["chunks"] == 7  # 161 environments in chunks of 24
    _, here = _json(["duty-map", str(cfg), "--scheduler", "none"], capsys)
    assert here.pop("compute") is None
    there.pop("compute")
    assert here == there
    from hiac_design import load_config

    plain = tmp_path / "plain.toml"
    plain.write_text("")
    # where the cells run is not part of what is signed: the same configuration digest
    assert load_config(cfg).digest() == load_config(plain).digest()
    assert load_config(cfg).compute.chunk_size == 24
    cfg.write_text("[compute]\nworkers = 0\n")
    assert main(["duty-map", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert "error: compute.workers: must be a whole number >= 1" in err and err.count("\n") == 1
    cfg.write_text('[compute]\nscheduler = "somewhere"\n')
    assert main(["duty-map", str(cfg)]) == 2
    assert "compute.scheduler: expected local, none or a scheduler address" in \
        capsys.readouterr().err


def _busy_worker(client, proc, timeout=60.0):
    """The address of a worker with a task of ``proc`` (the scheduler's view), waited for."""
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < timeout:
        assert proc.poll() is None, proc.communicate()
        busy = [w for w, keys in client.processing().items() if keys]
        if busy:
            return busy[0]
        time.sleep(0.05)
    raise AssertionError("no task reached the cluster")


def _cli(*argv):
    return subprocess.Popen([sys.executable, "-m", "hiac_design.cli", *argv],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=ROOT)


def test_a_worker_killed_mid_run_is_retried(scheduler, tmp_path, capsys):
    """A worker's process killed while it runs a chunk: Dask sends the chunk to another
    worker (its nanny starts a new one), the JSON equals the in-process run's and the
    compute block counts the chunks that ran again. Every robot run goes to the cluster (the
    executor reaches every engine, however deep): the 21 duty cycles of the validation and
    the 21 of the robot without Coulomb friction, which says why the two α* differ, two runs
    a chunk (11 chunks each)."""
    argv = ["validate", "--robot", "two-link", "--environment-stiffness", "150",
            "--chunk-size", "2"]
    _, here = _json(argv, capsys)
    with distributed.Client(scheduler, set_as_default=False) as client:
        pids = client.run(os.getpid)
        proc = _cli(*argv, "--scheduler", scheduler, "--json", "--quiet")
        os.kill(pids[_busy_worker(client, proc)], signal.SIGKILL)
        out, err = proc.communicate(timeout=300)
        assert proc.returncode in (0, 1), err
        client.wait_for_workers(2, timeout=60)  # the nanny's new worker, for the next test
    there = json.loads(out)
    assert there["compute"]["retried"] >= 1 and there["compute"]["chunks"] == 2 * 11
    here.pop("compute")
    there.pop("compute")
    assert there == here and "coulomb" in json.dumps(here).lower()


def test_ctrl_c_cancels_the_cluster_and_keeps_the_old_report(scheduler, tmp_path):
    """SIGINT mid-run: exit 130 with one line, the folder's old report untouched, and
    nothing of the run left on the cluster."""
    out = tmp_path / "report"
    out.mkdir()
    (out / "report.json").write_text('{"old": true}\n')
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    with distributed.Client(scheduler, set_as_default=False) as client:
        proc = _cli("signoff", str(ROOT / "examples" / "two_link.toml"), "-o", str(out),
                    "--scheduler", scheduler, "--quiet")
        _busy_worker(client, proc)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 130, err
        assert err.count("\n") == 1 and "interrupted: nothing written" in err
        t0 = time.perf_counter()
        while any(client.processing().values()) and time.perf_counter() - t0 < 30:
            time.sleep(0.1)
        assert not any(client.processing().values())
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


@pytest.mark.parametrize("server", ["silent", "http"])
def test_a_listener_that_is_not_a_scheduler_is_refused_within_the_timeout(server, monkeypatch,
                                                                           capsys):
    """A listener that never speaks, or an HTTP server (it waits for a request), at the
    --scheduler address: exit 2 naming --scheduler within the probe's one budget for the
    connect and the handshake (here 0.5 s; 3 s by default, so the command ends within the 5 s
    the docs promise), before distributed's handshake, which would wait for ever."""
    import http.server
    import socket
    import threading

    from hiac_design import compute
    from hiac_design.cli import main

    # the default leaves the command's start-up (about 1.5 s) inside the documented 5 s
    assert compute.PROBE_TIMEOUT + 1.5 <= compute.CONNECT_TIMEOUT == 5.0
    monkeypatch.setattr(compute, "PROBE_TIMEOUT", 0.5)
    if server == "http":
        srv = http.server.HTTPServer(("127.0.0.1", 0), http.server.BaseHTTPRequestHandler)
        port = srv.server_address[1]
        threading.Thread(target=srv.serve_forever, daemon=True).start()
    else:
        srv = socket.socket()
        srv.bind(("127.0.0.1", 0))
        srv.listen(4)
        port = srv.getsockname()[1]
    try:
        code = main(["region", "--scheduler", f"tcp://127.0.0.1:{port}", "--quiet"])
    finally:
        (srv.shutdown if server == "http" else srv.close)()
    err = capsys.readouterr().err
    assert code == 2 and "--scheduler: no Dask scheduler at" in err, err
    assert "within 0.5 s: it did not answer" in err and err.count("\n") == 1


def test_a_local_cluster_leaves_nothing_and_says_nothing_of_dask(tmp_path, monkeypatch,
                                                                 capsys):
    """--scheduler local with the dashboard's port 8787 taken: no 'Port 8787 is already in
    use' warning from distributed, and its scratch space (dask-scratch-space) lives in a
    folder of the run's own, removed when it ends — nothing is left in the temporary folder.
    On a machine of 2 cores it says, once, that the local cluster will not be faster here;
    on more it says nothing."""
    import socket
    import tempfile

    from hiac_design.cli import main
    from hiac_design.compute import local_cluster_note

    assert local_cluster_note(8) == local_cluster_note(None) == ""
    assert "1 core(s)" in local_cluster_note(1)
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    taken = socket.socket()
    try:
        taken.bind(("0.0.0.0", 8787))
        taken.listen(1)
    except OSError:
        pass  # something else holds it: the condition this test needs
    try:
        code = main(["region", "--model", "implementation", "--alpha", "0:1:3", "--delta",
                     "0.002:0.004:2", "--scheduler", "local", "--workers", "1"])
    finally:
        taken.close()
    err = capsys.readouterr().err
    assert code == 0 and "8787" not in err and "UserWarning" not in err, err
    assert err.count("will not be faster here") == 1, err
    assert list(tmp_path.iterdir()) == []


def _sigint_disposition(queue):  # run in a spawned process: what it inherited
    import signal

    queue.put(signal.getsignal(signal.SIGINT) is signal.SIG_IGN)


def test_a_local_clusters_workers_ignore_ctrl_c_and_its_housekeeping_is_quiet():
    """A local cluster's workers are spawned with SIGINT ignored — a process spawned inside
    the context inherits it (Ctrl-C reaches every process of the run; each worker printed its
    own KeyboardInterrupt: 45 stderr lines on a sign-off, now the toolbox's one) — and the
    handler is restored after; distributed's warnings are errors only meanwhile, here and, by
    DASK_LOGGING__DISTRIBUTED, in the workers; both restored after."""
    import logging
    import multiprocessing as mp
    import os
    import signal

    from hiac_design._dask import _quiet_cluster, _workers_ignore_ctrl_c

    before = signal.getsignal(signal.SIGINT)
    ctx = mp.get_context("spawn")  # as distributed's nannies start their workers
    q = ctx.Queue()
    with _workers_ignore_ctrl_c():
        p = ctx.Process(target=_sigint_disposition, args=(q,))
        p.start()
        p.join(60)
    assert q.get(timeout=10) is True
    assert signal.getsignal(signal.SIGINT) is before
    p = ctx.Process(target=_sigint_disposition, args=(q,))  # outside: Ctrl-C as usual
    p.start()
    p.join(60)
    assert q.get(timeout=10) is False

    log = logging.getLogger("distributed")
    level, env = log.level, os.environ.get("DASK_LOGGING__DISTRIBUTED")
    with _quiet_cluster():
        assert log.level == logging.ERROR and os.environ["DASK_LOGGING__DISTRIBUTED"] == "error"
    assert log.level == level and os.environ.get("DASK_LOGGING__DISTRIBUTED") == env


def test_design_on_a_cluster_judges_the_same_candidates(scheduler, tmp_path, capsys):
    """``design --scheduler``: the Sobol sample's candidates, one task each, judged on the
    workers: the same candidates, the same design and the same files as in this process
    (the ``compute`` block aside)."""
    argv = ["design", str(ROOT / "examples" / "optimal.toml"), "--candidates", "8",
            "--refine", "8"]  # the same candidates judged, not the default's 160 more
    _, here = _json([*argv, "-o", str(tmp_path / "here")], capsys)
    _, there = _json([*argv, "-o", str(tmp_path / "there"), "--scheduler", scheduler],
                     capsys)
    assert there["compute"]["scheduler"] == scheduler and here["compute"] is None
    assert there["compute"]["chunks"] >= 8
    strip = ("compute", "output")
    assert {k: v for k, v in here.items() if k not in strip} == {
        k: v for k, v in there.items() if k not in strip}
    for name in ("config.toml", "report.json", "gains.yaml"):
        assert (tmp_path / "here" / name).read_bytes() == (tmp_path / "there" / name
                                                            ).read_bytes(), name


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for(path: Path, text: str, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if path.exists() and text in path.read_text(errors="replace"):
            return
        time.sleep(0.2)
    raise AssertionError(f"{text!r} not in {path} after {seconds} s")


def test_a_scheduler_lost_mid_run_is_one_line_and_the_old_report_kept(tmp_path):
    """The scheduler killed (SIGKILL) while a sign-off's cells run on its worker: the command
    exits 1 ("result not usable") within a minute, with one line on stderr naming
    --scheduler and the loss, and the earlier report in the folder kept as it was; before, a
    CancelledError and 32 lines of distributed's tracebacks (exit 3), or a hang."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    logs = {n: tmp_path / f"{n}.log" for n in ("scheduler", "worker")}
    sched = subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--port", str(port),
                              "--no-dashboard"], stdout=subprocess.DEVNULL,
                             stderr=logs["scheduler"].open("w"))
    worker = None
    try:
        _wait_for(logs["scheduler"], "Scheduler at", 60)
        worker = subprocess.Popen([sys.executable, "-m", "dask", "worker", address,
                                   "--nworkers", "1", "--nthreads", "1", "--no-dashboard"],
                                  stdout=subprocess.DEVNULL, stderr=logs["worker"].open("w"))
        _wait_for(logs["scheduler"], "Register worker", 60)
        out = tmp_path / "report"
        out.mkdir()  # the report of an earlier run, which a failed one must leave as it is
        (out / "report.json").write_text('{"earlier": true}')
        run = subprocess.Popen([sys.executable, "-m", "hiac_design.cli", "signoff",
                                str(ROOT / "examples" / "two_link.toml"), "-o", str(out),
                                "--scheduler", address, "--quiet"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        _wait_for(logs["worker"], "Starting established connection", 60)
        time.sleep(8)  # its cells are running (the arm's sign-off takes ~40 s there)
        assert run.poll() is None, "the sign-off ended before the scheduler was killed"
        sched.kill()
        _, err = run.communicate(timeout=60)
        assert run.returncode == 1, err
        lines = err.strip().splitlines()
        assert len(lines) == 1 and "--scheduler" in lines[0] and "lost mid-run" in lines[0], err
        assert [p.name for p in out.iterdir()] == ["report.json"]  # the old report kept
        assert (out / "report.json").read_text() == '{"earlier": true}'

    finally:
        for p in (sched, worker):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait(timeout=30)


def test_a_loss_the_client_does_not_notice_ends_the_wait(tmp_path, monkeypatch):
    """The scheduler killed while the client keeps its status "running" (what a reset
    connection did in CI: distributed never reconnected nor cancelled, and the sign-off waited
    for ever): the heartbeat misses its answers, every wait ends with ClusterLostError within
    MISSES * (HEARTBEAT + HEARTBEAT_TIMEOUT) s of the loss, and the cluster block says so."""
    import distributed

    from hiac_design import _dask, compute
    from hiac_design.exceptions import ClusterLostError

    async def unnoticed(self):  # the loss unseen: no reconnect, no cancelled future
        self.status = "running"

    monkeypatch.setattr(distributed.Client, "_reconnect", unnoticed)
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    log = tmp_path / "scheduler.log"
    sched = subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--port", str(port),
                              "--no-dashboard"], stdout=subprocess.DEVNULL,
                             stderr=log.open("w"))
    worker = None
    try:
        _wait_for(log, "Scheduler at", 60)
        worker = subprocess.Popen([sys.executable, "-m", "dask", "worker", address,
                                   "--nworkers", "1", "--nthreads", "1", "--no-dashboard"],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        _wait_for(log, "Register worker", 60)
        waited = []

        def lose_the_scheduler():
            with compute.cluster(compute.Compute(scheduler=address), robot=False) as (ex, _):
                f = compute.submit(ex, time.sleep, 300)
                sched.kill()
                killed = time.monotonic()
                with pytest.raises(ClusterLostError):
                    f.result(timeout=120)
                waited.append(time.monotonic() - killed)
                with pytest.raises(ClusterLostError):  # nothing more is sent to it
                    compute.submit(ex, time.sleep, 0)

        with pytest.raises(ClusterLostError, match="no answer to 2 heartbeats") as lost:
            lose_the_scheduler()
        assert lost.value.parameter == "--scheduler"
        [waited] = waited
        bound = _dask.MISSES * (_dask.HEARTBEAT + _dask.HEARTBEAT_TIMEOUT) + 5.0
        assert waited < bound, (waited, bound)
    finally:
        for p in (sched, worker):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait(timeout=30)
