"""The output policy of a results file: never over an input of the run or a file that is not a gfocli
results file, and one writer at a time (a lock held for the whole run)."""

from __future__ import annotations

import os
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from ..exceptions import ResultsFileError
from .probe import results_file_problem


def check_output(path: str | Path, inputs: Iterable[str | Path] = ()) -> bool:
    """Refuse (ResultsFileError) to write a results file over an input of the run or over a file that is
    not a gfocli results file; True when an earlier results file would be replaced."""
    path = Path(path)
    target = path.resolve()
    for p in inputs:
        if Path(p).resolve() == target:
            raise ResultsFileError(
                f"{path}: is an input of the scenario; refusing to overwrite it (choose another -o)"
            )
    if not os.path.lexists(path):
        return False
    if path.is_file() and not OutputLock.held_by_us(path):
        OutputLock(path).release()  # refused at once when another writer holds it
    why = results_file_problem(path)
    if why is not None:
        raise ResultsFileError(f"{path}: {why}; refusing to overwrite it (remove it or choose another -o)")
    return True


class OutputLock:
    """An exclusive lock on a results file for the whole run: ``flock`` on the sidecar ``<name>.lock``.

    A second writer of the same file is refused at once (ResultsFileError), with the process ID the holder
    wrote into the sidecar. The sidecar is removed on release; a writer that locked a sidecar another one
    was removing retries on the new one.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.lock_path = self.path.with_name(self.path.name + ".lock")
        self._fd: int | None = None
        try:
            import fcntl
        except ImportError:  # no flock on this platform: no lock
            return
        while True:
            try:
                fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as err:
                raise ResultsFileError(
                    f"{self.path}: cannot create the lock file {self.lock_path}: {err.strerror or err}"
                ) from err
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = _read_pid(fd)
                os.close(fd)
                raise ResultsFileError(
                    f"{self.path}: another gfo run{holder} is writing this file; wait for it to finish or "
                    "choose another -o"
                ) from None
            except OSError as err:
                os.close(fd)
                raise ResultsFileError(
                    f"{self.path}: cannot lock {self.lock_path}: {err.strerror or err}"
                ) from err
            try:
                same = os.stat(self.lock_path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)  # its holder removed it as we locked it: lock the current one
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd
        OutputLock._held[self.path.resolve()] = self

    #: lock files this process holds, by results-file path
    _held: dict[Path, OutputLock] = {}

    @classmethod
    def held_by_us(cls, path: str | Path) -> bool:
        return Path(path).resolve() in cls._held

    def release(self) -> None:
        OutputLock._held.pop(self.path.resolve(), None)
        if self._fd is None:
            return
        fd, self._fd = self._fd, None
        try:
            os.unlink(self.lock_path)  # while still holding the lock
        except OSError:
            pass
        os.close(fd)


#: how long :func:`create_hdf5` waits for a reader's HDF5 file lock to go away
READER_LOCK_WAIT_S = 2.0


def create_hdf5(h5py: Any, path: Path, **kwargs: Any) -> Any:
    """``h5py.File(path, "w", locking=False, **kwargs)`` once no other process has ``path`` open, waiting
    up to :data:`READER_LOCK_WAIT_S` for it.

    A reader holds HDF5's file lock (``flock`` on the file) for as long as it has the file open: a reader
    polling the path (a watcher, ``gfo report`` on the file a run is about to replace) for a moment, one
    with the file open in a notebook for good. HDF5's own locking in the writer meets such a reader
    twice: its create truncates the file *before* it takes the lock (a failed create leaves the earlier
    file empty), and starting SWMR mode unlocks and locks again (a reader in between fails the run). So
    the writer does not use HDF5's lock: our writers are kept apart by :class:`OutputLock`, and readers
    by the superblock's written-by-a-writer flag, which HDF5 sets in every file opened for writing
    (readers other than SWMR ones refuse such a file). Readers that have the file open are waited
    for before the create truncates it; one that keeps it open gets a one-line
    :class:`ResultsFileError` saying so, and the earlier file is left as it was.
    """
    deadline = time.monotonic() + READER_LOCK_WAIT_S
    pause = 0.005
    while _opened_elsewhere(path):
        if time.monotonic() >= deadline:
            raise ResultsFileError(
                f"{path}: a reader has this file open (HDF5's file lock, in this process or another); close "
                "it there or choose another -o"
            )
        time.sleep(pause)
        pause = min(2 * pause, 0.1)
    return h5py.File(path, "w", locking=False, **kwargs)


def _opened_elsewhere(path: Path) -> bool:
    """True while a process holds an HDF5 file lock (``flock``) on ``path``."""
    try:
        import fcntl
    except ImportError:
        return False
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return False  # not there (yet): the create says what is wrong
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    except OSError:
        return False  # no flock on this file system: HDF5 will not lock either
    finally:
        os.close(fd)  # releases the test lock
    return False


def _read_pid(fd: int) -> str:
    try:
        text = os.pread(fd, 32, 0).decode().strip()
    except (OSError, UnicodeDecodeError):
        return ""
    return f" (process {text})" if text.isdigit() else ""


__all__ = ["READER_LOCK_WAIT_S", "OutputLock", "check_output", "create_hdf5"]
