"""Reading mesh files for collision hulls: STL (binary or ASCII) and OBJ vertices."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from kinteach_gui.core.errors import InputError

MESH_SUFFIXES = (".stl", ".obj")
#: Largest mesh file read [bytes].
MAX_MESH_BYTES = 64_000_000


def read_mesh_vertices(path: Path) -> np.ndarray:
    """Unique vertices (k, 3) of a mesh file; raises `InputError` for missing, unknown or broken files."""
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise InputError(f"{path.name}: unsupported mesh format; expected one of {', '.join(MESH_SUFFIXES)}")
    try:
        if not path.is_file():
            raise InputError(f"mesh {path} is not a regular file; expected an .stl or .obj file")
        if path.stat().st_size > MAX_MESH_BYTES:
            raise InputError(f"mesh {path} is {path.stat().st_size / 1e6:.0f} MB; a mesh is at most "
                             f"{MAX_MESH_BYTES / 1e6:.0f} MB (its convex hull is what counts: simplify it)")
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(f"mesh {path} cannot be read: {exc.strerror or exc}") from None
    vertices = _obj(data) if suffix == ".obj" else _stl(data)
    if not np.all(np.isfinite(vertices)):
        bad = int(np.count_nonzero(~np.isfinite(vertices).all(axis=1)))
        raise InputError(f"mesh {path}: {bad} of its {len(vertices)} vertices are not finite numbers (NaN or infinite)")
    if len(vertices) < 4:
        raise InputError(f"mesh {path} has no usable volume ({len(vertices)} vertices; at least 4 needed)")
    return np.unique(vertices, axis=0)


def _stl(data: bytes) -> np.ndarray:
    if data[:5].lower() == b"solid" and b"facet" in data[:1024]:
        rows = [line.split()[1:4] for line in data.decode("ascii", "replace").splitlines() if line.strip().startswith("vertex")]
        try:
            return np.array(rows, dtype=float).reshape(-1, 3)
        except ValueError:
            raise InputError("ASCII STL with a malformed vertex line") from None
    if len(data) < 84:
        raise InputError(f"binary STL truncated: {len(data)} bytes, the header alone needs 84")
    count = int.from_bytes(data[80:84], "little")
    if len(data) < 84 + 50 * count:
        raise InputError(f"binary STL truncated: {count} triangles announced, {(len(data) - 84) // 50} present")
    records = np.frombuffer(data, dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]), count=count, offset=84)
    return records["v"].reshape(-1, 3).astype(float)


def _obj(data: bytes) -> np.ndarray:
    rows = [line.split()[1:4] for line in data.decode("utf-8", "replace").splitlines() if line.startswith("v ")]
    try:
        return np.array(rows, dtype=float).reshape(-1, 3)
    except ValueError:
        raise InputError("OBJ with a malformed 'v' line") from None
