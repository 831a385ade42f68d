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

__all__ = ["atomic_write_bytes", "atomic_write_text", "atomic_write_csv", "atomic_savez", "atomic_savefig", "atomic_save_vtu",
           "have_meshio"]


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


def atomic_write_csv(path, rows, columns) -> None:
    """``rows`` (dicts) as CSV with the header ``columns`` (extra keys left out), atomically."""
    import csv

    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(columns), extrasaction="ignore")
    w.writeheader()
    w.writerows(rows)
    atomic_write_text(path, buf.getvalue())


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


def have_meshio() -> bool:
    """Whether the optional ParaView writer (meshio, ``pip install jaxsph[paraview]``) is installed."""
    import importlib.util

    return importlib.util.find_spec("meshio") is not None


def atomic_save_vtu(path, points, **point_data) -> None:
    """Particles as a VTK unstructured grid (``.vtu``, ParaView opens it):
    ``points`` (N, d) in metres (padded to 3D with zeros), one vertex cell per
    particle, and ``point_data`` arrays (N,) or (N, d) (vectors padded to 3
    components).  Written with meshio, atomically."""
    import meshio
    import numpy as np

    pts = np.asarray(points, np.float64)
    n, d = pts.shape
    pad = lambda a: np.pad(a, ((0, 0), (0, 3 - a.shape[1]))) if a.ndim == 2 and a.shape[1] < 3 else a  # noqa: E731
    data = {k: pad(np.asarray(v, np.float64)) for k, v in point_data.items()}
    mesh = meshio.Mesh(pad(pts), [("vertex", np.arange(n).reshape(-1, 1))], point_data=data)
    with tempfile.TemporaryDirectory(dir=Path(path).parent) as tmp:
        scratch = Path(tmp) / Path(path).name
        meshio.write(scratch, mesh, file_format="vtu")
        atomic_write_bytes(path, scratch.read_bytes())
