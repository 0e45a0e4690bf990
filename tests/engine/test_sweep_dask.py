"""Sweeps on a real Dask cluster: a scheduler and two workers as separate processes on 127.0.0.1.

One worker is killed (SIGKILL) in the middle of a sweep: the scheduler gives its tasks to the
other worker and the table comes out complete, one row per run.
"""
from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("distributed")

import coordsim
from coordsim.cli import main as cli_main
from coordsim.engine.sweep import results_store as rs
from coordsim.engine.sweep import sweep as sw
from coordsim.engine.sweep.dask_executor import DaskExecutor
from coordsim.engine.errors import DiagramError
from coordsim.engine.simulate import simulate

CH8 = Path(coordsim.__file__).parent / "diagrams" / "ch8_delay_margins.yaml"



def _wait(cond, timeout, what):
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > timeout:
            raise TimeoutError(what)
        time.sleep(0.05)


def _address(sfile: Path) -> str | None:
    try:
        return json.loads(sfile.read_text())["address"]
    except (OSError, ValueError, KeyError):
        return None


@pytest.fixture(scope="module")
def scheduler(tmp_path_factory):
    folder = tmp_path_factory.mktemp("dask")
    sfile = folder / "scheduler.json"
    with open(folder / "scheduler.log", "w") as log:
        proc = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                                 "--port", "0", "--dashboard-address", "127.0.0.1:0", "--scheduler-file", str(sfile)],
                                stdout=log, stderr=subprocess.STDOUT)
        try:
            _wait(lambda: _address(sfile) is not None, 60, "the Dask scheduler did not start")
            yield _address(sfile)
        finally:
            proc.kill()
            proc.wait(10)


@pytest.fixture
def two_workers(scheduler, tmp_path):
    """Two worker processes (one thread each, no nanny: the process we kill is the worker)."""
    import distributed

    with contextlib.ExitStack() as stack:
        procs = []
        for i in range(2):
            log = stack.enter_context(open(tmp_path / f"worker{i}.log", "w"))
            procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", scheduler,
                                           "--nthreads", "1", "--no-nanny", "--dashboard-address", "127.0.0.1:0",
                                           "--host", "127.0.0.1", "--name", f"w{i}", "--memory-limit", "0"],
                                          stdout=log, stderr=subprocess.STDOUT))
        try:
            with distributed.Client(scheduler, timeout=30, set_as_default=False) as c:
                c.wait_for_workers(2, timeout=60)
            yield procs
        finally:
            for p in procs:
                p.kill()
                p.wait(10)


def _pid(row) -> int:
    return int(row["worker"].split()[1])  # "pid 1234 on HOST"


def test_a_batched_sweep_on_the_cluster_matches_in_process(scheduler, two_workers, write_text, capsys, delay_loop_text):
    path = write_text(delay_loop_text, "delay_loop.yaml")
    pts = sw.grid({"delay.high": [0.0, 0.03, 0.06, 0.09]})
    inline = sw.sweep(path, pts, seeds=range(6))
    with DaskExecutor(scheduler) as ex:
        assert ex.workers == 2
        res = sw.sweep(path, pts, seeds=range(6), executor=ex, batch_size=4)
        # a bad name or a diagram that does not build stops before anything reaches the cluster
        sent = []
        real_map = ex.map
        ex.map = lambda fn, items: sent.append(items) or real_map(fn, items)
        with pytest.raises(DiagramError, match="did you mean 'delay.high'"):
            sw.sweep(path, [{"delay.hgh": 0.05}], seeds=range(4), executor=ex)
        with pytest.raises(DiagramError, match="0 <= low <= high"):
            sw.sweep(path, [{"delay.low": 0.05, "delay.high": 0.01}], seeds=range(4), executor=ex)
        assert sent == []
    assert res.info["path"] == "batched" and res.info["executor"] == "DaskExecutor" and res.info["batches"] == 6
    strip = lambda rows: [{k: v for k, v in r.items() if k not in ("wall_time_s", "compile_time_s", "worker")}
                          for r in rows]
    assert strip(res.rows) == strip(inline.rows)
    workers = {p.pid for p in two_workers}
    assert {_pid(r) for r in res.rows} <= workers  # run by the worker processes, not here
    # the CLI sends the same sweep with --scheduler
    out = Path(path).parent / "cli"
    rc = cli_main(["sweep", str(path), "--grid", "delay.high=0.0,0.09", "--seeds", "0:3", "--scheduler", scheduler,
                   "-o", str(out), "-q"])
    text = capsys.readouterr().out
    assert rc == 0 and "DaskExecutor" in text and "8 ok" in text
    assert {_pid(r) for r in rs.read_rows(out)} <= workers


def test_killing_a_worker_mid_sweep_loses_no_run_and_duplicates_none(scheduler, two_workers, tmp_path):
    # per-configuration compilation (servo.kp is not tunable): every unit compiles and runs for a
    # while, so the killed worker is busy with a unit when it dies
    pts = sw.grid({"servo.kp": [150.0 + 5.0 * i for i in range(12)]})
    victim = two_workers[0]
    seen = {}

    with DaskExecutor(scheduler, retries=2) as ex:
        def progress(done, total, row):
            if not seen and done >= total // 3:
                info = ex.client.scheduler_info()["workers"]
                busy = {info[a]["name"]: len(keys) for a, keys in ex.client.processing().items() if a in info}
                seen.update(busy=busy, done=done)
                os.kill(victim.pid, signal.SIGKILL)

        res = sw.sweep(CH8, pts, seeds=[0, 1], executor=ex, batch_size=2, progress=progress,
                       results_dir=tmp_path / "res")
    assert victim.wait(10) == -signal.SIGKILL
    assert seen["busy"].get("w0", 0) >= 1  # the victim held work when it died
    assert res.info["path"] == "compiled" and res.info["lost"] == 0
    ids = [r["run_id"] for r in res.rows]
    assert len(ids) == 24 and len(set(ids)) == 24 and all(r["status"] == "ok" for r in res.rows)
    stored = rs.read_rows(tmp_path / "res")
    assert sorted(r["run_id"] for r in stored) == sorted(ids)  # the Parquet table: complete, no duplicate
    pids = {_pid(r) for r in res.rows}
    assert two_workers[1].pid in pids and pids <= {p.pid for p in two_workers}
    after = [r for r in res.rows if _pid(r) == two_workers[1].pid]
    assert len(after) > 24 - seen["done"] - 1  # the survivor did the victim's share too
    # the numbers are those of single runs
    for r in res.rows[::7]:
        single = simulate(CH8, {"servo.kp": r["servo.kp"]}, seed=r["seed"]).metrics
        assert r["J"] == pytest.approx(single["J"], rel=1e-12) and r["e2_max_late"] == pytest.approx(
            single["e2_max_late"], rel=1e-12)


def test_local_cluster_when_no_scheduler_is_given(write_text, delay_loop_text):
    path = write_text(delay_loop_text, "delay_loop.yaml")
    with sw.make_executor("dask", 2) as ex:
        assert isinstance(ex, DaskExecutor) and ex.address.startswith("tls://127.0.0.1:")
        res = sw.sweep(path, sw.grid({"delay.high": [0.0, 0.09]}), seeds=range(4), executor=ex)
    assert res.counts()["ok"] == 8 and all(_pid(r) != os.getpid() for r in res.rows)


@pytest.mark.parametrize("address", ["nothost", "tcp://host", "tcp://host:port", "host:12:34"])
def test_a_malformed_scheduler_address_is_an_argument_error(address):
    with pytest.raises(DiagramError, match=f"--scheduler expects an address tcp://HOST:PORT .*got '{address}'"):
        DaskExecutor(address)


def _try_task(address: str, security) -> str:
    """'ran' if a client with ``security`` (None: plain) ran a task on the cluster at ``address``."""
    import distributed

    kwargs = {"security": security} if security is not None else {}
    try:
        with distributed.Client(address, timeout=5, set_as_default=False, **kwargs) as c:
            return "ran" if c.submit(os.getpid).result(timeout=10) else "no result"
    except Exception as exc:  # noqa: BLE001 - any refusal will do; the test only needs it not to run
        return f"refused ({type(exc).__name__})"


def test_the_local_cluster_is_private():
    """Only holders of the executor's in-memory certificate reach its scheduler: a plain TCP
    client, a TLS client with another certificate and a client of another user are refused."""
    from distributed.security import Security

    with DaskExecutor(workers=1) as ex:
        assert ex.address.startswith("tls://")
        assert ex.client.submit(os.getpid).result(timeout=30) != os.getpid()  # its own client works
        assert _try_task(ex.address.replace("tls://", "tcp://"), None).startswith("refused")
        assert _try_task(ex.address, Security.temporary()).startswith("refused")


NOBODY = 65534
ATTACK = ("import os, sys, distributed; from distributed.security import Security\n"
          "address, how = sys.argv[1], sys.argv[2]\n"
          "kw = {'security': Security.temporary()} if how == 'own-certificate' else {}\n"
          "try:\n"
          "    with distributed.Client(address, timeout=5, set_as_default=False, **kw) as c:\n"
          "        print('ran', os.getuid(), c.run_on_scheduler(os.getuid))\n"
          "except Exception as e:\n"
          "    print('refused', type(e).__name__)\n")


def _other_user_python() -> tuple[list[str], dict]:
    """A Python that uid 65534 can run and that imports distributed: this interpreter, or (when it
    sits in a home other users cannot enter) the system's interpreter of the same version with
    this environment's site-packages on its path (read-only for it); else skip."""
    import shutil

    import distributed

    if os.geteuid() != 0:
        pytest.skip("needs root to run a client as another user")
    site = str(Path(distributed.__file__).resolve().parents[1])
    env = {"PATH": "/usr/bin:/bin", "HOME": "/tmp", "PYTHONPATH": site}
    v = sys.version_info
    for exe in (sys.executable, shutil.which(f"python{v.major}.{v.minor}", path="/usr/local/bin:/usr/bin:/bin")):
        if exe is None:
            continue
        try:
            probe = subprocess.run([exe, "-c", "import sys, distributed; print(sys.version_info[:2])"], user=NOBODY,
                                   cwd="/", env=env, capture_output=True, text=True, timeout=60)
        except (PermissionError, OSError):
            continue
        if probe.returncode == 0 and probe.stdout.strip() == str((v.major, v.minor)):
            return [exe, "-c", ATTACK], env
    pytest.skip("no interpreter that another user can run imports distributed here")


def test_another_local_user_cannot_submit_work(scheduler):
    """A client run as uid 65534 reaches an unprotected scheduler (it runs code there: the hole the
    local cluster closes) but not the sweep's own cluster, with no certificate or with its own."""
    argv, env = _other_user_python()
    attack = [*argv]

    def as_nobody(address: str, how: str) -> str:
        out = subprocess.run([*attack, address, how], user=NOBODY, cwd="/", env=env, capture_output=True, text=True,
                             timeout=90)
        return out.stdout.strip() or out.stderr[-2000:]

    # the control: uid 65534 runs code as this user on a plain scheduler
    assert as_nobody(scheduler, "plain") == f"ran {NOBODY} {os.getuid()}"
    with DaskExecutor(workers=1) as ex:
        assert ex.address.startswith("tls://")
        for address, how in [(ex.address, "own-certificate"), (ex.address, "plain"),
                             (ex.address.replace("tls://", "tcp://"), "plain")]:
            said = as_nobody(address, how)
            assert said.startswith("refused"), (address, how, said)
