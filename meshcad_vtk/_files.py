"""Atomic file writes (a temporary beside the target, then a rename), shared by the io and
cad layers: a failed write never leaves a half-written output behind.

Two guarantees beyond the rename:

- :func:`staged` defers every rename to the end of a block, so a run that fails anywhere
  leaves none of its outputs (and the files they would have replaced stay as they were).
- A temporary never outlives its process, even one killed by SIGKILL: a watchdog (a
  ``/bin/sh`` in its own session, reading the temporaries' names on a pipe) removes them
  when the pipe closes, that is, when this process ends however it ends.
"""

from __future__ import annotations

import os
import shutil
import secrets
import subprocess
import threading
from contextlib import contextmanager

from .errors import InputError

#: The watchdog: names arrive one per line; at end of input (the parent is gone) each that
#: is still there is removed. It ignores the terminal's signals, which reach the parent.
_WATCHDOG = ('trap "" INT HUP TERM QUIT; set -f; n=0; '
             'while IFS= read -r p; do n=$((n+1)); eval "p$n=\\$p"; done; '
             'i=1; while [ "$i" -le "$n" ]; do eval "rm -rf -- \\"\\$p$i\\""; i=$((i+1)); done')


class _Watchdog:
    """One per process, started on first use; best effort (no /bin/sh: no watchdog)."""

    def __init__(self):
        self.proc = None
        self.pid = None
        self.lock = threading.Lock()

    def guard(self, path):
        if "\n" in path:
            return
        with self.lock:
            if self.pid != os.getpid():  # first use, or a forked child: its own watchdog
                self.proc, self.pid = None, os.getpid()
                try:
                    self.proc = subprocess.Popen(
                        ["/bin/sh", "-c", _WATCHDOG], stdin=subprocess.PIPE,
                        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                        start_new_session=True, close_fds=True)
                except OSError:
                    return
            if self.proc is None:
                return
            try:
                self.proc.stdin.write(os.path.abspath(path).encode() + b"\n")
                self.proc.stdin.flush()
            except OSError:
                self.proc = None


_watchdog = _Watchdog()
#: The open :func:`staged` block's pending renames, or None outside one.
_stage = None
_stage_lock = threading.Lock()


def temporary(folder, suffix="", *, directory=False):
    """A new, private ``.meshcad-*`` file (or folder) in ``folder``. Its name reaches the
    watchdog before it exists, so no kill can fall between the two."""
    for _ in range(100):
        tmp = os.path.join(folder, f".meshcad-{secrets.token_hex(6)}{suffix}")
        _watchdog.guard(tmp)
        try:
            if directory:
                os.mkdir(tmp, 0o700)
            else:
                os.close(os.open(tmp, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o600))
            return tmp
        except FileExistsError:
            continue
    raise InputError(f"{folder}: cannot make a temporary file there.")


def _commit(tmp, path):
    """Move ``tmp`` to ``path``; a folder replaces a folder (the old one is moved aside
    first, as a rename cannot replace a non-empty folder)."""
    if os.path.isdir(tmp) and os.path.isdir(path):
        old = temporary(os.path.dirname(os.path.abspath(path)), directory=True)
        os.rmdir(old)
        os.rename(path, old)
        os.rename(tmp, path)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(tmp, path)


def _discard(tmp):
    if os.path.isdir(tmp):
        shutil.rmtree(tmp, ignore_errors=True)
    elif os.path.lexists(tmp):
        os.unlink(tmp)


def _finish(tmp, path):
    """Rename now, or at the end of the open :func:`staged` block."""
    if _stage is not None:
        _stage.append((tmp, path))
    else:
        _commit(tmp, path)


@contextmanager
def staged():
    """Hold back every atomic rename in the block until it ends without an error; on an
    error (or Ctrl-C) remove every temporary written in it, so nothing is written."""
    global _stage
    with _stage_lock:
        if _stage is not None:
            raise RuntimeError("staged() blocks do not nest")
        _stage = pending = []
    try:
        yield
    except BaseException:
        _stage = None
        for tmp, _ in pending:
            _discard(tmp)
        raise
    _stage = None
    try:
        for i, (tmp, path) in enumerate(pending):
            _commit(tmp, path)
    except OSError as exc:
        for tmp, _ in pending[i:]:
            _discard(tmp)
        raise InputError(f"{path}: cannot write ({exc}).") from exc


def _check_folder(path):
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise InputError(f"{path}: output folder {folder} does not exist.")
    if not os.access(folder, os.W_OK):
        raise InputError(f"{path}: output folder {folder} is not writable.")
    return folder


@contextmanager
def _atomic(path, *, directory):
    path = os.fspath(path)
    folder = _check_folder(path)
    if directory and os.path.lexists(path) and not os.path.isdir(path):
        raise InputError(f"{path}: is a file; a folder of that name is needed.")
    if not directory and os.path.isdir(path):
        raise InputError(f"{path}: is a folder; give a file name.")
    tmp = temporary(folder, "" if directory else os.path.splitext(path)[1],
                    directory=directory)
    try:
        yield tmp
        # The temporary is private (0600/0700); give it the mode a plain open() would.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, (0o777 if directory else 0o666) & ~umask)
        _finish(tmp, path)
    except BaseException:
        _discard(tmp)
        raise


def atomic_path(path):
    """A context manager: a temporary path beside ``path``, renamed over ``path`` on
    success only (at the end of the open :func:`staged` block, if any).

    The directory must exist and be writable, else :class:`InputError` names it.
    """
    return _atomic(path, directory=False)


def atomic_folder(path):
    """As :func:`atomic_path`, for a folder: a temporary folder that replaces ``path``
    (the old folder whole) on success only."""
    return _atomic(path, directory=True)


def atomic_write_text(path, text):
    """Write ``text`` to ``path`` through a temporary file and a rename."""
    with atomic_path(path) as tmp:
        try:
            with open(tmp, "w", encoding="utf-8") as fh:
                fh.write(text)
        except OSError as exc:
            raise InputError(f"{path}: cannot write ({exc}).") from exc


def json_default(o):
    """``json.dumps(default=...)`` for numpy scalars and arrays."""
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")
