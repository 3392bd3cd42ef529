"""Batches on a real Dask cluster: a scheduler and two workers on 127.0.0.1 (subprocesses,
bounded in time, always stopped)."""

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from conftest import cli, one_line_error

from spmkit.cli import main

pytest.importorskip("distributed")

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "src" / "spmkit" / "scenarios" / "paper.toml"
GENERAL = ROOT / "examples" / "general_spm_scenario.toml"
START_TIMEOUT = 60.0


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop(proc):
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(10)


class Cluster:
    def __init__(self, log_dir):
        self.log_dir = log_dir
        self.port = _free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        self.procs = []
        self.workers = []

    def _start(self, args, name):
        log = open(self.log_dir / f"{name}.log", "w")
        proc = subprocess.Popen([sys.executable, "-m", *args], stdout=log,
                                stderr=subprocess.STDOUT, env=os.environ | {
                                    "MPLBACKEND": "Agg", "OMP_NUM_THREADS": "1"})
        self.procs.append(proc)
        return proc

    def start(self):
        self._start(["distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port",
                     str(self.port), "--no-dashboard"], "scheduler")
        deadline = time.monotonic() + START_TIMEOUT
        while True:
            try:
                socket.create_connection(("127.0.0.1", self.port), timeout=1).close()
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise RuntimeError("the scheduler did not start") from None
                time.sleep(0.2)
        for k in range(2):
            self.add_worker(f"w{k}")
        from distributed import Client

        with Client(self.address, timeout=START_TIMEOUT) as client:
            client.wait_for_workers(2, timeout=START_TIMEOUT)
        return self

    def add_worker(self, name):
        w = self._start(["distributed.cli.dask_worker", self.address, "--nthreads", "1",
                         "--no-nanny", "--no-dashboard", "--name", name], name)
        self.workers.append(w)
        return w

    def stop(self):
        for p in reversed(self.procs):
            _stop(p)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    c = Cluster(tmp_path_factory.mktemp("dask-logs"))
    try:
        yield c.start()
    finally:
        c.stop()


def _batch(folder, n):
    """``n`` copies of the paper scenario, with different avoidance durations."""
    folder.mkdir()
    text = PAPER.read_text()
    for k in range(n):
        (folder / f"s{k}.toml").write_text(text.replace(
            "avoidance_duration = 1.0", f"avoidance_duration = {1.0 + 0.05 * k}"))
    assert "avoidance_duration = 1.0" in text
    return folder


def _plan_part(folder):
    doc = json.loads((folder / "plan.json").read_text())
    return {k: doc[k] for k in ("success", "trajectory", "detours", "stats", "verification",
                                "baseline", "via", "scenario")}


def test_a_batch_on_dask_gives_the_files_of_a_local_run(cluster, tmp_path, capsys):
    src = _batch(tmp_path / "in", 3)
    assert main(["plan", str(src), "--out", str(tmp_path / "local"), "--quiet", "--jobs", "1",
                 "--no-figures"]) == 0
    capsys.readouterr()
    assert main(["plan", str(src), "--out", str(tmp_path / "dask"), "--json", "--no-figures",
                 "--scheduler", cluster.address]) == 0
    rows = json.loads(capsys.readouterr().out)["plans"]
    assert [Path(r["out"]).name for r in rows] == ["s0", "s1", "s2"]
    assert all(r["success"] for r in rows)
    for k in range(3):
        local, remote = tmp_path / "local" / f"s{k}", tmp_path / "dask" / f"s{k}"
        assert _plan_part(local) == _plan_part(remote)
        assert sorted(p.name for p in local.iterdir()) == sorted(
            p.name for p in remote.iterdir())
        for name in ("trajectory.csv", "trajectory_ros.yaml", "trajectory.npz"):
            assert (local / name).read_bytes() == (remote / name).read_bytes(), name
        manifest = json.loads((remote / "manifest.json").read_text())
        assert manifest["complete"] and "plan.json" in manifest["files"]


def test_a_scenario_that_fails_on_a_worker_is_its_own_row(cluster, tmp_path, capsys):
    src = tmp_path / "in"
    src.mkdir()
    shutil.copy(PAPER, src / "paper.toml")
    shutil.copy(GENERAL, src / "general.toml")
    # --fk neural: the paper scenario plans; the general SPM has no network (raises there)
    code = main(["plan", str(src), "--out", str(tmp_path / "o"), "--json", "--no-figures",
                 "--fk", "neural", "--scheduler", cluster.address])
    out = capsys.readouterr()
    rows = {Path(r["scenario"]).stem: r for r in json.loads(out.out)["plans"]}
    assert code == 2 and "needs a network" in rows["general"]["error"]
    assert rows["paper"]["success"] and (tmp_path / "o" / "paper" / "plan.json").is_file()
    assert not (tmp_path / "o" / "general").exists()
    assert out.err.count("\n") == 1 and out.err.startswith("spmkit: error in")


def test_a_missing_scheduler_is_one_line_and_exit_2_within_seconds(tmp_path):
    start = time.monotonic()
    proc = subprocess.run([sys.executable, "-m", "spmkit", "plan", "--out",
                           str(tmp_path / "o"), "--scheduler",
                           f"tcp://127.0.0.1:{_free_port()}"], capture_output=True, text=True,
                          timeout=60)
    took = time.monotonic() - start
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert "cannot reach a Dask scheduler" in proc.stderr and took < 20
    assert not (tmp_path / "o").exists()


def test_an_atlas_sweep_on_dask_is_the_local_sweep(cluster, tmp_path, capsys):
    argv = ["atlas", "--no-maps", "--sweep", "alpha1=50:90:5,alpha2=60:90:4",
            "--samples", "256", "--quiet"]
    assert main([*argv, "--out", str(tmp_path / "local"), "--jobs", "1"]) == 0
    assert main([*argv, "--out", str(tmp_path / "dask"), "--scheduler", cluster.address]) == 0
    assert (tmp_path / "local" / "sweep.csv").read_bytes() == \
        (tmp_path / "dask" / "sweep.csv").read_bytes()
    doc = json.loads((tmp_path / "dask" / "atlas.json").read_text())
    assert doc["sweep"]["scheduler"] == cluster.address and doc["sweep"]["geometries"] == 20


def test_a_design_on_dask_is_the_local_design(cluster, tmp_path, capsys):
    from test_design import SMALL

    spec = tmp_path / "spec.toml"
    spec.write_text(SMALL.replace("evaluations = 80", "evaluations = 48"), encoding="utf-8")
    docs = []
    for name, extra in (("local", []), ("dask", ["--scheduler", cluster.address])):
        assert main(["design", str(spec), "--out", str(tmp_path / name), "--quiet",
                     "--no-figures", *extra]) == 0
        doc = json.loads((tmp_path / name / "design.json").read_text())
        for key in ("seconds",):
            doc.pop(key)
        doc["certificate"].pop("seconds")
        for row in doc["certified_designs"]:
            row["certificate"].pop("seconds")
        docs.append(doc)
    capsys.readouterr()
    assert docs[0] == docs[1] and docs[0]["certificate"]["proven"]
    assert (tmp_path / "local" / "design.toml").read_bytes() == \
        (tmp_path / "dask" / "design.toml").read_bytes()


def test_a_worker_killed_mid_batch_loses_no_scenario(cluster, tmp_path):
    from spmkit.batch import plan_on_dask
    from spmkit.cli.common import load_scenario as _load_scenario

    src = _batch(tmp_path / "in", 6)
    paths = sorted(src.glob("*.toml"))
    tasks = [(p, tmp_path / "o" / p.stem, _load_scenario(p, None)) for p in paths]
    from distributed import Client

    victim = cluster.workers[0]
    seen, busy = [], []
    with Client(cluster.address, timeout=30) as client:
        name = victim.args[victim.args.index("--name") + 1]
        address = next(a for a, w in client.scheduler_info()["workers"].items()
                       if w["name"] == name)

        def on_done(row):
            seen.append(row)
            if len(seen) == 1:  # kill a worker while it runs a task
                deadline = time.monotonic() + 30
                while not client.processing([address])[address]:
                    assert time.monotonic() < deadline, "the worker never got a task"
                    time.sleep(0.005)
                busy.append(client.processing([address])[address])
                victim.send_signal(signal.SIGKILL)

        rows = plan_on_dask(tasks, cluster.address, fk=None, figures=False, on_done=on_done,
                            client=client)
    assert victim.wait(10) == -signal.SIGKILL and busy and busy[0]
    assert [Path(r["out"]).name for r in rows] == [p.stem for p in paths]
    assert all(r["success"] and r["error"] is None for r in rows)
    for p in paths:
        assert json.loads((tmp_path / "o" / p.stem / "plan.json").read_text())["success"]
    cluster.add_worker("w-replacement")  # leave the cluster as it was for other tests


@pytest.mark.parametrize("address", ["nonsense", "http://127.0.0.1:1", "tcp://host:port", " "])
def test_a_malformed_scheduler_address_is_one_line(tmp_path, capsys, address):
    assert main(["plan", "--out", str(tmp_path / "o"), "--scheduler", address]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "scheduler" in err
    assert not (tmp_path / "o").exists()


def test_a_server_that_is_not_a_scheduler_is_one_line_and_exit_2(tmp_path):
    import threading

    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()
    port = server.getsockname()[1]

    def answer_garbage():
        server.settimeout(30)
        try:
            while True:
                conn, _ = server.accept()
                conn.sendall(b"HTTP/1.1 200 OK\r\n\r\n" + b"\xff" * 64)
                conn.close()
        except OSError:
            pass

    threading.Thread(target=answer_garbage, daemon=True).start()
    try:
        proc = subprocess.run([sys.executable, "-m", "spmkit", "plan", "--out",
                               str(tmp_path / "o"), "--scheduler", f"tcp://127.0.0.1:{port}"],
                              capture_output=True, text=True, timeout=60)
    finally:
        server.close()
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert proc.stderr.startswith("spmkit: error: cannot connect to")


# ------------------------------------------------------------ careless and hostile input
# (each failed on the code before the fix it guards: the trust rounds' findings)
def test_a_server_that_accepts_and_never_answers_is_refused_within_the_timeout(tmp_path):
    pytest.importorskip("distributed")
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()
    port = server.getsockname()[1]
    held = []
    stop = threading.Event()

    def accept():
        server.settimeout(0.5)
        while not stop.is_set():
            try:
                held.append(server.accept()[0])  # accept, then stay silent
            except OSError:
                continue

    threading.Thread(target=accept, daemon=True).start()
    try:
        t0 = time.perf_counter()
        other = tmp_path / "other.toml"
        other.write_text(PAPER.read_text())
        res = cli("plan", PAPER, other, "--out", tmp_path / "o", "--scheduler",
                  f"tcp://127.0.0.1:{port}", timeout=60)
        assert "sent no Dask handshake" in one_line_error(res)
        assert time.perf_counter() - t0 < 20
    finally:
        stop.set()
        for c in held:
            c.close()
        server.close()
