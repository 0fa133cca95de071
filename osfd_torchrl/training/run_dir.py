"""A run directory belongs to one run at a time: an OS lock held while training, a fresh run only in an
empty directory, and every file replaced whole (a temp file with a unique name, then ``os.replace``).
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

from ..errors import ConfigError, RunWriteError
from .faults import pause_point

# what Hydra itself writes into the run directory before the task function runs (its record and the
# job log, ``<hydra.job.name>.log``)
HYDRA_OWN = (".hydra", "train.log")
LOCK_FILE = ".lock"  # RunLock's
TMP_SUFFIX = ".osfd-tmp"


class RunLock:
    """An exclusive, non-blocking OS lock on ``<run>/.lock`` (``filelock``: ``flock``, which the kernel
    drops when the process dies, SIGKILL included; filelock's soft lock where a file system has none).
    The empty lock file stays behind, as it must for every run to lock the same inode."""

    def __init__(self, run_dir: Path) -> None:
        from filelock import FileLock

        self.run_dir = Path(run_dir)
        self._lock = FileLock(str(self.run_dir / LOCK_FILE))

    def __enter__(self) -> RunLock:
        from filelock import Timeout

        try:
            self._lock.acquire(timeout=0)
        except Timeout:
            raise ConfigError(f"{self.run_dir} is in use by another run (its lock is held); one run directory, "
                              "one run at a time") from None
        except OSError as err:  # a read-only file system, no permission: the run could write nothing there
            raise RunWriteError(f"{self.run_dir}: cannot take the run's lock ({err.strerror or err}): a run "
                                "directory must be writable") from None
        return self

    def __exit__(self, *exc) -> None:
        self._lock.release()


def check_fresh(run_dir: Path) -> None:
    """A new run starts in an empty directory (Hydra's own ``.hydra/`` and job log aside)."""
    own = {*HYDRA_OWN, LOCK_FILE}
    try:
        from hydra.core.hydra_config import HydraConfig

        own.add(f"{HydraConfig.get().job.name}.log")
    except ValueError:  # not under @hydra.main
        pass
    used = sorted(p.name for p in Path(run_dir).iterdir() if p.name not in own)
    if used:
        shown = ", ".join(used[:4]) + (", ..." if len(used) > 4 else "")
        raise ConfigError(f"{run_dir} already holds a run ({shown}): continue it with resume=true, or start this "
                          "run in a new directory")


def replace_atomically(path: Path, write: Callable[[object], None], *, binary: bool = True,
                       point: str | None = None, frames: int = 0) -> None:
    """``write(f)`` into a uniquely named temp file next to ``path``, flush it to disk, rename it over
    ``path``: readers (and a resume after a kill) see the old file or the new one, never a part."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=TMP_SUFFIX)
    try:
        try:
            with os.fdopen(fd, "wb" if binary else "w", **({} if binary else {"newline": ""})) as f:
                write(f)
                f.flush()
                os.fsync(f.fileno())
        except (OSError, RuntimeError) as err:  # a full disk, a file-size limit; torch.save's own RuntimeError
            raise RunWriteError(f"{path}: could not be written ({_reason(err)}); the previous {path.name}, if "
                                "any, is unchanged") from None
        if point is not None:
            pause_point(point, frames)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def _reason(err: Exception) -> str:
    """The system's reason for a failed write in a few words (torch.save's error is a C++ trace whose
    telling line is ``... file write failed`` / an errno text)."""
    if isinstance(err, OSError) and err.strerror:
        return err.strerror
    lines = [ln.strip() for ln in str(err).splitlines() if ln.strip()]
    if lines and "inline_container" in lines[0]:  # torch.save's writer lost bytes: the OS refused the write
        return f"the write stopped part-way: a full disk or a file-size limit (torch: {lines[0][:120]})"
    telling = next((ln for ln in lines if "failed" in ln or "No space" in ln or "too large" in ln), None)
    return (telling or (lines[0] if lines else type(err).__name__))[:200]


def write_text(path: Path, text: str) -> None:
    replace_atomically(path, lambda f: f.write(text), binary=False)


def write_torch(path: Path, obj) -> None:
    import torch

    replace_atomically(path, lambda f: torch.save(obj, f))


def remove_stale_temps(run_dir: Path) -> list[Path]:
    """Temp files a killed run left behind (only ever ours: the run holds the directory's lock)."""
    stale = sorted(Path(run_dir).rglob(f"*{TMP_SUFFIX}"))
    for p in stale:
        with contextlib.suppress(FileNotFoundError):
            p.unlink()
    return stale
