"""Running many scenarios: locally (joblib processes) or on a Dask cluster.

The unit of work is one scenario: plan it, render every output file.  Locally
the workers write into the output folders themselves.  On Dask
(``--scheduler tcp://HOST:PORT``) the workers need no shared file system:
each returns its files as bytes and this process writes them, each scenario's
set swapped in whole (see :func:`spmkit._io.output_transaction`).  A worker
that dies mid-task loses nothing: the scheduler runs the task again
elsewhere.  A scenario that fails is its own row; the others complete.

The cluster must be trusted: Dask moves tasks and results as pickles, so a
hostile scheduler or worker can run code in this process (the file names a
worker returns are still checked to stay inside their output folder).
"""

from __future__ import annotations

import shutil
import tempfile
import uuid
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from ._io import output_transaction
from ._version import __version__
from .errors import ClusterError, SpmkitError

__all__ = ["CONNECT_TIMEOUT", "TASK_RETRIES", "plan_on_dask", "plan_remote", "result_row"]

#: Seconds to wait for the scheduler before giving up (a clear error, exit 2).
CONNECT_TIMEOUT = 5.0
#: Times Dask re-runs a task that raised an unexpected error (a lost worker is re-run
#: by the scheduler anyway, up to its ``allowed-failures``).
TASK_RETRIES = 2


def result_row(path: Path, out_dir: Path, result: Any) -> dict[str, Any]:
    """The JSON-serialisable summary row of one planned scenario."""
    return {"scenario": str(path), "name": result.scenario.name or path.stem,
            "out": str(out_dir), "success": result.success, "reason": result.reason,
            "error": None, "fk": result.fk, "wall_time_s": result.wall_time,
            "detours": [d.to_dict() for d in result.detours],
            "min_kci": result.stats.min_kci, "mean_kci": result.stats.mean_kci,
            "min_clearance": result.stats.min_clearance,
            "joint_path_length": result.stats.joint_path_length,
            "duration": result.trajectory.duration, "profile": result.trajectory.profile,
            "limits": ({k: v["ratio"] for k, v in result.verification.limits.items()}
                       if result.verification is not None else {}),
            "min_joint_margin": result.stats.min_joint_margin,
            "min_interference_distance": result.stats.min_interference_distance,
            "certified_min_interference_distance":
                result.stats.certified_min_interference_distance,
            "unit": result.scenario.body.unit if result.scenario.body is not None else None,
            "notes": list(result.notes)}


def error_row(path: Path, out_dir: Path, exc: BaseException) -> dict[str, Any]:
    """The row of a scenario that could not be planned (a user mistake, an I/O error)."""
    return {"scenario": str(path), "name": path.stem, "out": str(out_dir), "success": False,
            "reason": "", "error": str(exc), "fk": None, "wall_time_s": 0.0, "detours": []}


def plan_remote(path: str, scenario: Any, fk: str | None, figures: bool
                ) -> tuple[dict[str, Any], dict[str, bytes]]:
    """Plan ``scenario`` and render its outputs in memory: (row, {relative path: bytes}).

    Runs on a Dask worker.  The row's ``out`` is filled in by the caller; a
    user mistake is returned as an error row (no retry: it would fail again).
    """
    from .planner import plan
    from .planner.sizes import EXPORT_RATE
    from .report.outputs import write_all

    tmp = Path(tempfile.mkdtemp(prefix="spmkit-task-"))
    try:
        try:
            result = plan(scenario, fk=fk)
            write_all(result, tmp, rate=max(scenario.options.rate, EXPORT_RATE),
                       figures=figures, viewer=True)
        except (SpmkitError, OSError) as exc:
            return error_row(Path(path), Path(""), exc), {}
        files = {p.relative_to(tmp).as_posix(): p.read_bytes()
                 for p in sorted(tmp.rglob("*")) if p.is_file()}
        return result_row(Path(path), Path(""), result), files
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _worker_version() -> str:
    return __version__


def connect(address: str, timeout: float = CONNECT_TIMEOUT) -> Any:
    """A ``distributed.Client`` of the scheduler at ``address`` whose workers run spmkit.

    Raises
    ------
    ClusterError
        dask.distributed is not installed, the scheduler does not answer within
        ``timeout`` s, it has no worker, or a worker cannot import this spmkit
        version.
    """
    try:
        from distributed import Client
    except ImportError:
        raise ClusterError("--scheduler needs dask.distributed: pip install "
                           "'spmkit[dask]'") from None
    if not isinstance(address, str) or not address.strip():
        raise ClusterError("the scheduler address is empty (give tcp://HOST:PORT)")
    _probe(address, timeout)  # nothing listening: fail fast, before dask's own retries
    try:
        client = Client(address, timeout=timeout, set_as_default=False)
    except Exception as exc:  # refused, timed out, or a server that is not a scheduler
        _discard_failed_client(exc)
        why = (f"no Dask scheduler answered within {timeout:g} s"
               if isinstance(exc, OSError | TimeoutError)
               else "the server there does not speak the Dask protocol")
        raise ClusterError(f"cannot connect to {address}: {why} ({type(exc).__name__}: "
                           f"{' '.join(str(exc).split())[:160]})") from None
    try:
        client.wait_for_workers(1, timeout=timeout)
        versions = client.run(_worker_version)
    except (OSError, TimeoutError) as exc:
        client.close()
        raise ClusterError(f"the Dask scheduler at {address} has no worker "
                           f"({type(exc).__name__})") from None
    except Exception as exc:  # a worker cannot unpickle the function: no spmkit there
        client.close()
        raise ClusterError(f"the Dask workers cannot run spmkit ({type(exc).__name__}: "
                           f"{str(exc)[:200]}); install spmkit {__version__} on every "
                           "worker") from None
    wrong = {w: v for w, v in versions.items() if v != __version__}
    if wrong:
        client.close()
        worker, version = next(iter(wrong.items()))
        raise ClusterError(f"the Dask worker {worker} runs spmkit {version}, this is "
                           f"{__version__}: install the same version everywhere")
    return client


def _probe(address: str, timeout: float) -> None:
    """Refuse at once a ``tcp://HOST:PORT`` address where nothing accepts connections."""
    import socket
    from urllib.parse import urlsplit

    try:
        parts = urlsplit(address if "://" in address else f"tcp://{address}")
        host, port = parts.hostname, parts.port
    except ValueError as exc:
        raise ClusterError(f"{address!r} is not a scheduler address (tcp://HOST:PORT): "
                           f"{exc}") from None
    if parts.scheme not in ("tcp", "tls") or not host or port is None:
        raise ClusterError(f"{address!r} is not a scheduler address (tcp://HOST:PORT)")
    try:
        sock = socket.create_connection((host, port), timeout=timeout)
    except OSError as exc:
        raise ClusterError(f"cannot reach a Dask scheduler at {address} "
                           f"({type(exc).__name__}: {exc})") from None
    # over plain TCP a Dask server speaks first (its handshake): a server that accepts and
    # stays silent is not one, and Client() would wait on it without a timeout (over TLS
    # the client speaks first)
    first = b"tls"
    try:
        if parts.scheme == "tcp":
            sock.settimeout(timeout)
            first = sock.recv(1)
    except OSError:
        first = b""
    finally:
        sock.close()
    if not first:
        raise ClusterError(f"the server at {address} accepted the connection but sent no Dask "
                           f"handshake within {timeout:g} s (not a Dask scheduler?)")


def _discard_failed_client(exc: BaseException) -> None:
    """Close the half-built Client a failed ``Client(...)`` left in its traceback.

    Its ``__del__`` would otherwise try to close it at exit, wait 10 s and
    print a traceback of its own.
    """
    from distributed import Client

    tb = exc.__traceback__
    while tb is not None:
        obj = tb.tb_frame.f_locals.get("self")
        if isinstance(obj, Client):
            try:
                obj.close(timeout=1)
            except Exception:  # it is being thrown away
                pass
            obj.status = "closed"
        tb = tb.tb_next


def plan_on_dask(tasks: Sequence[tuple[Path, Path, Any]], address: str, *,
                 fk: str | None, figures: bool,
                 on_done: Callable[[dict[str, Any]], None] | None = None,
                 client: Any = None) -> list[dict[str, Any]]:
    """Plan ``(path, out_dir, scenario)`` tasks on the Dask cluster at ``address``.

    Each scenario's files are written into its ``out_dir`` (replaced whole) as
    its task finishes; ``on_done(row)`` is called then (a progress bar).
    Returns the rows in the order of ``tasks``.  ``client``: an existing
    ``distributed.Client`` to use instead of connecting.
    """
    from distributed import as_completed

    own = client is None
    client = connect(address) if own else client
    try:
        run = uuid.uuid4().hex  # keys of this run only, never an earlier run's futures
        futures = [client.submit(plan_remote, str(path), scenario, fk, figures,
                                 key=f"spmkit-plan-{run}-{k}", retries=TASK_RETRIES,
                                 pure=False)
                   for k, (path, _, scenario) in enumerate(tasks)]
        index = {f.key: k for k, f in enumerate(futures)}
        rows: list[dict[str, Any] | None] = [None] * len(tasks)
        for future in as_completed(futures, loop=client.loop):
            k = index[future.key]
            path, out_dir, _ = tasks[k]
            try:
                row, files = future.result()
            except Exception as exc:  # the task itself crashed TASK_RETRIES + 1 times
                row, files = error_row(path, out_dir, exc), {}
            row["out"] = str(out_dir)
            if files:
                try:
                    _write_files(out_dir, files)
                except (SpmkitError, OSError) as exc:
                    row = error_row(path, out_dir, exc)
            rows[k] = row
            future.release()
            if on_done is not None:
                on_done(row)
        return [r for r in rows if r is not None]
    finally:
        if own:
            client.close()


def _write_files(out_dir: Path, files: dict[str, bytes]) -> None:
    """Write a task's files into ``out_dir`` (swapped in whole, with its manifest)."""
    with output_transaction(out_dir) as tmp:
        for name, data in files.items():
            target = (tmp / name).resolve()
            if tmp.resolve() not in target.parents:  # a file name from elsewhere
                raise ClusterError(f"a worker returned a file outside its folder: {name!r}")
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(data)
