"""Atomic output: a file a user asked for is either whole or absent.

Each writer writes to a temporary file in the target's directory, flushes and
fsyncs it, gives it the permissions a new file gets under the user's umask
(0644 under umask 022: the temporary file's private 0600 would survive the
rename), then ``os.replace``s it over the target (atomic on POSIX).
"""
from __future__ import annotations

import contextlib
import io
import os
import tempfile
from pathlib import Path

__all__ = ["atomic_write_bytes", "atomic_write_text", "atomic_savez", "atomic_savefig"]


def _new_file_mode() -> int:
    """0666 less the process's umask (read by setting and restoring it)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


@contextlib.contextmanager
def _atomic(path):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            yield f
            f.flush()
            os.fchmod(f.fileno(), _new_file_mode())
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def atomic_write_bytes(path, data: bytes) -> None:
    with _atomic(path) as f:
        f.write(data)


def atomic_write_text(path, text: str) -> None:
    atomic_write_bytes(path, text.encode())


def atomic_savez(path, **arrays) -> None:
    """``numpy.savez_compressed`` to ``path``, atomically."""
    import numpy as np

    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    atomic_write_bytes(path, buf.getvalue())


def atomic_savefig(fig, path, **kw) -> None:
    """``fig.savefig`` to ``path`` (format from its suffix), atomically."""
    buf = io.BytesIO()
    fmt = Path(path).suffix.lstrip(".") or "png"
    fig.savefig(buf, format=fmt, **kw)
    atomic_write_bytes(path, buf.getvalue())
