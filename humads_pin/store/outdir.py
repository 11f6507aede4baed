"""Output folders: checked before any work, locked while a command writes, removed again when a
command that created one stops on bad input.

Every command that writes an output folder (overtake, validate-impedance, sweep, report) holds
:func:`output_folder` around its work, so two commands never mix their files in one folder.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import shutil
from collections.abc import Iterable, Iterator
from pathlib import Path

from humads_pin.core.config import quote
from humads_pin.core.errors import InputError


def prepare_output_dir(path: str | Path) -> Path:
    """Create ``path`` if needed and check it is a writable folder, before any work is done."""
    if not str(path).strip():
        raise InputError("--out '' is invalid: allowed: a folder path (--out . for this folder)")
    d = Path(path)
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(
            f"--out {quote(str(d))} cannot be created: {exc.strerror}; allowed: a writable folder"
        ) from None
    if not d.is_dir():
        raise InputError(f"--out {quote(str(d))} is not a folder; allowed: a writable folder")
    if not os.access(d, os.W_OK | os.X_OK):
        raise InputError(f"--out {quote(str(d))} is not writable; allowed: a writable folder")
    return d


def _created_dirs(d: Path) -> list[Path]:
    """The folders ``prepare_output_dir(d)`` would create, outermost first."""
    made = []
    p = d.absolute()
    try:
        while not p.exists() and p != p.parent:
            made.append(p)
            p = p.parent
    except OSError as exc:  # a name too long, say
        raise InputError(
            f"--out {quote(str(d))} is invalid ({exc.strerror}); allowed: a writable folder"
        ) from None
    return made[::-1]


@contextlib.contextmanager
def locked(out: Path, tmp_dirs: Iterable[Path] = ()) -> Iterator[None]:
    """Hold an exclusive lock on folder ``out``: one humads command writes to it at a time.

    Under the lock, temporary files of a killed writer (``.NAME.tmp-PID``, see
    hdf5.atomic_path) in ``out`` and ``tmp_dirs`` are removed: no live writer can own them.
    """
    fd = os.open(out, os.O_RDONLY)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise InputError(
                f"--out {quote(str(out))} is in use by another humads command; allowed: a "
                "folder no running command writes to"
            ) from None
        for d in (out, *tmp_dirs):
            for tmp in d.glob(".*.tmp-*") if d.is_dir() else ():
                tmp.unlink(missing_ok=True)
        yield
    finally:
        os.close(fd)


@contextlib.contextmanager
def output_folder(path: str | Path, tmp_dirs: Iterable[str] = ()) -> Iterator[Path]:
    """Check, create and lock an output folder for the block.

    If the block ends with bad input (InputError), or with a diverged simulation before any
    file was written, a folder this call created is removed again with its contents, so a
    failed command leaves nothing behind.
    """
    made = _created_dirs(Path(path)) if str(path).strip() else []
    out = prepare_output_dir(path)
    try:
        with locked(out, [out / t for t in tmp_dirs]):
            yield out
    except InputError:
        _remove(made)
        raise
    except BaseException:  # a diverged run, an interrupt, a bug: an empty new folder goes
        if made and made[-1].is_dir() and not any(made[-1].iterdir()):
            _remove(made)
        raise


def _remove(made: list[Path]) -> None:
    if made:
        shutil.rmtree(made[0], ignore_errors=True)
