"""Atomic file writes and output folders (private): a failed run never leaves a partial set."""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import secrets
import shutil
import signal
import tempfile
from collections.abc import Callable, Iterator
from datetime import UTC, datetime
from pathlib import Path
from typing import IO, Any


def atomic_write(path: str | os.PathLike[str], write: Callable[[IO[Any]], None], *,
                 binary: bool = False) -> Path:
    """Call ``write(file)`` on a temporary file beside ``path``, then rename it onto ``path``.

    The rename is atomic on POSIX file systems; if ``write`` raises, the
    temporary file is removed and ``path`` is left untouched.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    # Ctrl-C is held from the file's creation until the clean-up below is armed
    held = _HeldSignals()
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp",
                                   dir=target.parent)
    except BaseException:
        held.release()
        raise
    try:
        held.release()
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the file normal permissions
        with os.fdopen(fd, "wb" if binary else "w", **({} if binary else {"newline": ""})) as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


MANIFEST = "manifest.json"
_HELD = (signal.SIGINT, signal.SIGTERM)


class _HeldSignals:
    """SIGINT and SIGTERM noted, not acted on, until :meth:`release` (private).

    A signal mask cannot do this: other threads (BLAS, JAX) take a signal that
    the main thread blocks, and Python then runs the handler in the main thread
    anyway.  So the Python-level handlers are swapped for ones that only note
    the signal; ``release`` puts the old handlers back and runs them for what
    was noted (so a Ctrl-C raises ``KeyboardInterrupt`` there).  Python's
    handlers run only in the main thread, so elsewhere this does nothing.  A
    signal whose action is the default (SIGTERM in a program that installs no
    handler) ends the process at release, as it would have at once; the CLI
    installs handlers for both, so there every temporary is removed.
    """

    def __init__(self) -> None:
        import threading

        self.caught: list[tuple[int, Any]] = []
        self._previous: dict[int, Any] = {}
        if threading.current_thread() is not threading.main_thread():
            return
        for signum in _HELD:
            handler = signal.getsignal(signum)
            if handler not in (signal.SIG_IGN, None):
                self._previous[signum] = signal.signal(signum, self._note)

    def _note(self, signum: int, frame: Any) -> None:
        self.caught.append((signum, frame))

    def release(self) -> None:
        """Restore the handlers, then act on the signals that came meanwhile (idempotent)."""
        previous, self._previous = self._previous, {}
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        caught, self.caught = self.caught, []
        for signum, frame in caught:
            handler = previous[signum]
            if callable(handler):
                handler(signum, frame)
            else:  # SIG_DFL: what the signal would have done
                signal.raise_signal(signum)


def _foreign_entry(folder: Path) -> str | None:
    """Why ``folder`` (absent, or a folder) is not one spmkit may replace, or None if it may.

    It may if it is absent, empty, or holds a complete spmkit ``manifest.json``
    that lists every file in it (a file added since, or any other
    ``manifest.json``, protects the folder).  The manifest is read first: a
    folder without one is refused at its first entry, never walked whole (a large
    system folder costs nothing); with one, the walk stops at the first file it
    does not list.
    """
    if folder.is_symlink():
        return "it is a symbolic link (spmkit replaces a real folder, never a link's target)"
    if not folder.exists():
        return None
    try:
        doc = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        doc = None
    if doc is None:
        try:
            with os.scandir(folder) as it:
                first = next(it, None)
        except OSError as exc:
            return f"it cannot be read ({exc.strerror or exc})"
        if first is None:
            return None
        if first.is_dir(follow_symlinks=False) and _only_empty_dirs(Path(first.path)) and \
                not any(e.name != first.name for e in os.scandir(folder)):
            return "the folder holds sub-folders that spmkit did not write"
        return (f"the folder holds files that spmkit did not write (no {MANIFEST} of "
                f"spmkit's)")
    if not (isinstance(doc, dict) and doc.get("complete") is True and "spmkit_version" in doc
            and isinstance(doc.get("files"), dict)):
        return f"its {MANIFEST} is not one spmkit wrote"
    listed = set(doc["files"]) | {MANIFEST}
    stack = [(folder, "")]
    while stack:
        here, prefix = stack.pop()
        try:
            entries = list(os.scandir(here))
        except OSError as exc:
            return f"it cannot be read ({exc.strerror or exc})"
        for e in entries:
            rel = prefix + e.name
            if e.is_dir(follow_symlinks=False):
                stack.append((Path(e.path), rel + "/"))
            elif rel not in listed:
                return (f"the folder holds a file its {MANIFEST} does not list ({rel!r}), "
                        "which spmkit did not write")
    return None


def _only_empty_dirs(folder: Path) -> bool:
    """``folder`` holds only (empty) sub-folders, at most 1000 entries deep."""
    seen = 0
    stack = [folder]
    while stack:
        here = stack.pop()
        for e in os.scandir(here):
            seen += 1
            if seen > 1000 or not e.is_dir(follow_symlinks=False):
                return False
            stack.append(Path(e.path))
    return True


def check_output_folder(folder: str | os.PathLike[str]) -> Path:
    """Refuse an output folder that spmkit must not replace; returns it as a Path.

    A run replaces its output folder whole, so the folder must be absent,
    empty, or one that spmkit wrote: its ``manifest.json`` lists every file in
    it (see :func:`_foreign_entry`).
    """
    from .errors import OutputError

    out = check_batch_folder(folder)
    if out.resolve() == Path.cwd().resolve() or out.resolve() == Path(out.resolve().anchor):
        raise OutputError(f"{out}: refusing to replace the current or the root folder")
    why = _foreign_entry(out)
    if why is not None:
        raise OutputError(f"{out}: {why}; choose another output folder or empty it")
    return out


def check_batch_folder(folder: str | os.PathLike[str]) -> Path:
    """A folder to write into, absent or a folder; returns it as a Path.

    A batch writes its scenarios' folders into it and never replaces it
    itself; :func:`check_output_folder` adds what a folder replaced whole needs.
    """
    from .errors import OutputError

    if str(folder).strip() == "":
        raise OutputError("the output folder name is empty")
    out = Path(folder)
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out}: exists and is not a folder")
    check_writable(out)
    return out


def check_writable(path: str | os.PathLike[str]) -> None:
    """Refuse, before any work, a ``path`` that cannot be written: its nearest existing
    ancestor (``path`` itself if it exists) is not a folder one can create entries in
    (no permission, a read-only file system).  Probed by creating and removing an entry.
    """
    from .errors import OutputError

    here = Path(path).absolute()
    while not here.exists() and here != here.parent:
        here = here.parent
    if not here.is_dir():
        raise OutputError(f"{path}: cannot be written ({here} is not a folder)")
    probe = here / f".spmkit-probe.{os.getpid()}.{secrets.token_hex(6)}"
    held = _HeldSignals()  # (a Ctrl-C between the two calls would leave the probe behind)
    try:
        os.mkdir(probe)
        os.rmdir(probe)
    except OSError as exc:
        raise OutputError(f"{path}: cannot be written ({exc.strerror or exc} in {here})"
                          ) from None
    finally:
        held.release()


@contextlib.contextmanager
def output_transaction(folder: str | os.PathLike[str]) -> Iterator[Path]:
    """Write a set of files into a fresh temporary folder, then swap it in for ``folder``.

    Yields the temporary folder.  On success a ``manifest.json`` (every file's
    size and SHA-256) is added and the folder replaces ``folder`` whole, under an
    exclusive lock on the parent folder, so two runs into one folder leave the
    complete set of one of them, never a mix, and no stale file of an earlier
    run.  On any exception (also ``KeyboardInterrupt``) the temporary folder is
    removed and ``folder`` is left as it was.
    """
    out = check_output_folder(folder)
    parent = out.absolute().parent
    parent.mkdir(parents=True, exist_ok=True)
    # Ctrl-C is held from the folder's creation until the clean-up below is armed
    held = _HeldSignals()
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=parent))
    except BaseException:
        held.release()
        raise
    try:
        held.release()
        yield tmp
        _write_manifest(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o777 & ~umask)  # mkdtemp makes 0700
        lock = os.open(parent, os.O_RDONLY)
        try:
            fcntl.flock(lock, fcntl.LOCK_EX)  # Ctrl-C while waiting here acts at once
            # the swap is two renames: Ctrl-C is held until both are done
            held = _HeldSignals()
            try:
                check_output_folder(out)  # another process may have put something there
                if held.caught:  # a Ctrl-C that came meanwhile acts now, before the commit
                    held.release()
                old = None
                if out.exists():
                    old = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".old",
                                                dir=parent))
                    os.replace(out, old / "previous")
                os.replace(tmp, out)
                if old is not None:
                    shutil.rmtree(old, ignore_errors=True)
            finally:
                held.release()
        finally:
            os.close(lock)  # releases the lock
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


@contextlib.contextmanager
def batch_transaction(folder: str | os.PathLike[str]) -> Iterator[Path]:
    """Write a batch's scenario folders into a staging folder, then move them into ``folder``.

    Yields the staging folder (hidden, inside ``folder``: one file system); each
    scenario writes its outputs into ``staging / name`` (as :func:`output_transaction`
    does for one).  When the block ends without an exception, every folder written
    replaces its namesake in ``folder`` (which holds nothing else it would replace),
    under an exclusive lock on ``folder`` and with Ctrl-C held until all are in.  On
    any exception (also ``KeyboardInterrupt``) the staging folder is removed and
    ``folder`` is left as it was: an interrupted batch changes nothing.
    """
    out = check_batch_folder(folder)
    made = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    held = _HeldSignals()
    try:
        staging = Path(tempfile.mkdtemp(prefix=".spmkit-batch.", suffix=".tmp", dir=out))
    except BaseException:
        held.release()
        _remove_if_empty(out, made)
        raise
    try:
        held.release()
        yield staging
        done = sorted(p for p in staging.iterdir() if p.is_dir() and not p.name.startswith("."))
        lock = os.open(out, os.O_RDONLY)
        try:
            fcntl.flock(lock, fcntl.LOCK_EX)
            held = _HeldSignals()
            try:
                old = Path(tempfile.mkdtemp(prefix=".spmkit-batch.", suffix=".old", dir=out))
                for new in done:
                    target = out / new.name
                    check_output_folder(target)  # another process may have put something
                    if target.exists():
                        os.replace(target, old / new.name)
                    os.replace(new, target)
                shutil.rmtree(old, ignore_errors=True)
            finally:
                held.release()
        finally:
            os.close(lock)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        _remove_if_empty(out, made)  # (a container this batch made: not left behind empty)
        raise
    shutil.rmtree(staging, ignore_errors=True)


def _remove_if_empty(folder: Path, made: bool) -> None:
    """Remove ``folder`` if this run made it and it is empty."""
    if made:
        with contextlib.suppress(OSError):
            folder.rmdir()


def _write_manifest(folder: Path) -> None:
    from ._version import __version__

    files = {}
    for p in sorted(folder.rglob("*")):
        if p.is_file():
            files[p.relative_to(folder).as_posix()] = {
                "bytes": p.stat().st_size,
                "sha256": hashlib.sha256(p.read_bytes()).hexdigest()}
    doc = {"spmkit_version": __version__,
           "written": datetime.now(UTC).isoformat(timespec="seconds"),
           "complete": True, "files": files}
    atomic_write(folder / MANIFEST, lambda f: json.dump(doc, f, indent=2))
