"""Atomic file writes (a temporary file beside the target, then a rename), shared by the
io and cad layers: a failed write never leaves a half-written output behind."""

from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager

from .errors import InputError


@contextmanager
def atomic_path(path):
    """Yield a temporary path beside ``path``; rename it over ``path`` on success only.

    The directory must exist and be writable, else :class:`InputError` names it.
    """
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise InputError(f"{path}: output folder {folder} does not exist.")
    if not os.access(folder, os.W_OK):
        raise InputError(f"{path}: output folder {folder} is not writable.")
    suffix = os.path.splitext(path)[1]
    if os.path.isdir(path):
        raise InputError(f"{path}: is a folder; give a file name.")
    fd, tmp = tempfile.mkstemp(prefix=".meshcad-", suffix=suffix, dir=folder)
    os.close(fd)
    try:
        yield tmp
        # mkstemp makes the file private (0600); give it the mode a plain open() would.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def atomic_write_text(path, text):
    """Write ``text`` to ``path`` through a temporary file and a rename."""
    with atomic_path(path) as tmp:
        try:
            with open(tmp, "w", encoding="utf-8") as fh:
                fh.write(text)
        except OSError as exc:
            raise InputError(f"{path}: cannot write ({exc}).") from exc
