"""Point-cloud files: write and read PLY (Stanford polygon file format) vertices.

:func:`write_ply` writes ``x, y, z`` (float64, PLY ``double``) and optionally ``red, green,
blue`` (``uchar``) per vertex, as ASCII or binary little endian. :func:`read_ply` reads the
``vertex`` element of an ASCII, binary little endian or binary big endian PLY file, skipping
the other elements and properties. Faces and other elements are neither written nor returned.

Format reference: G. Turk, "The PLY polygon file format" (1994); P. Bourke's copy at
paulbourke.net/dataformats/ply/.
"""

from __future__ import annotations

import dataclasses
import itertools
import os
from typing import Any, BinaryIO, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from globalmatch import _validation as _v

__all__ = ["PointCloud", "read_ply", "write_ply"]

PlyFormat = Literal["ascii", "binary_little_endian"]
_WRITE_FORMATS: tuple[str, ...] = ("ascii", "binary_little_endian")

# PLY scalar types (both the original names and the sized ones) -> numpy, without byte order.
_PLY_TYPES: dict[str, str] = {
    "char": "i1",
    "int8": "i1",
    "uchar": "u1",
    "uint8": "u1",
    "short": "i2",
    "int16": "i2",
    "ushort": "u2",
    "uint16": "u2",
    "int": "i4",
    "int32": "i4",
    "uint": "u4",
    "uint32": "u4",
    "float": "f4",
    "float32": "f4",
    "double": "f8",
    "float64": "f8",
}
_BYTE_ORDER = {"ascii": "<", "binary_little_endian": "<", "binary_big_endian": ">"}
_COLORS = ("red", "green", "blue")


@dataclasses.dataclass(frozen=True, eq=False, repr=False)
class PointCloud:
    """Vertices read from a PLY file.

    Attributes
    ----------
    points : ndarray of float64, shape (N, 3)
        ``x, y, z`` of each vertex.
    colors : ndarray of uint8, shape (N, 3), or None
        ``red, green, blue`` of each vertex when the file has all three, else None.
    """

    points: NDArray[np.float64]
    colors: NDArray[np.uint8] | None

    def __repr__(self) -> str:
        return f"PointCloud(n_points={len(self.points)}, colors={self.colors is not None})"


# --------------------------------------------------------------------------------------------
# write


def write_ply(
    path: str | os.PathLike[str],
    points: ArrayLike,
    *,
    colors: ArrayLike | None = None,
    format: PlyFormat = "binary_little_endian",
) -> None:
    """Write a point cloud to a PLY file (vertices only).

    Parameters
    ----------
    path : str or os.PathLike
        File to create or overwrite.
    points : array_like, shape (N, 3)
        Finite ``x, y, z`` per point, written as PLY ``double`` (float64, exact round trip).
    colors : array_like of int, shape (N, 3), optional
        ``red, green, blue`` in [0, 255], written as ``uchar``.
    format : {"binary_little_endian", "ascii"}, optional
        Binary (default, compact) or ASCII (shortest round-trip decimals); both exact.

    Raises
    ------
    TypeError
        If ``path`` is not a str/PathLike, or ``points``/``colors`` have a wrong dtype.
    ValueError
        If ``points`` is not (N, 3) and finite, ``colors`` not (N, 3) in [0, 255], or
        ``format`` is unknown.

    Examples
    --------
    >>> import os, tempfile
    >>> import numpy as np
    >>> from globalmatch.io import read_ply, write_ply
    >>> path = os.path.join(tempfile.mkdtemp(), "cloud.ply")
    >>> write_ply(path, [[0, 0, 0], [1, 2, 3.5]], colors=[[255, 0, 0], [0, 0, 255]])
    >>> cloud = read_ply(path)
    >>> cloud
    PointCloud(n_points=2, colors=True)
    >>> cloud.points.tolist(), cloud.colors.tolist()
    ([[0.0, 0.0, 0.0], [1.0, 2.0, 3.5]], [[255, 0, 0], [0, 0, 255]])
    """
    file = _v.as_file_path(path, "path")
    pts = _v.as_real_matrix(points, "points")
    if pts.shape[1] != 3:
        raise ValueError(f"`points` must have shape (N, 3), one x, y, z row each, got {pts.shape}")
    rgb = None if colors is None else _v.as_colors(colors, pts.shape[0], "colors")
    fmt = _v.check_choice(format, "format", _WRITE_FORMATS)

    lines = ["ply", f"format {fmt} 1.0", "comment written by globalmatch"]
    lines.append(f"element vertex {pts.shape[0]}")
    lines += [f"property double {axis}" for axis in "xyz"]
    if rgb is not None:
        lines += [f"property uchar {c}" for c in _COLORS]
    lines.append("end_header")
    header = ("\n".join(lines) + "\n").encode("ascii")

    with open(file, "wb") as fh:
        fh.write(header)
        if fmt == "ascii":
            rows = [" ".join(repr(float(v)) for v in p) for p in pts]
            if rgb is not None:
                rows = [f"{r} {c[0]} {c[1]} {c[2]}" for r, c in zip(rows, rgb.tolist())]
            fh.write("".join(r + "\n" for r in rows).encode("ascii"))
        else:
            names = ["x", "y", "z"] + (list(_COLORS) if rgb is not None else [])
            dtype = np.dtype([(n, "<f8") for n in "xyz"] + [(c, "u1") for c in names[3:]])
            data = np.empty(pts.shape[0], dtype=dtype)
            for k, axis in enumerate("xyz"):
                data[axis] = pts[:, k]
            if rgb is not None:
                for k, c in enumerate(_COLORS):
                    data[c] = rgb[:, k]
            fh.write(data.tobytes())


# --------------------------------------------------------------------------------------------
# read


@dataclasses.dataclass
class _Element:
    name: str
    count: int
    # (name, numpy type) for scalars; (name, (count type, item type)) for lists
    properties: list[tuple[str, Any]]

    @property
    def has_lists(self) -> bool:
        return any(isinstance(t, tuple) for _, t in self.properties)


def _parse_header(fh: BinaryIO, file: str) -> tuple[str, list[_Element]]:
    first = fh.readline()
    if first.rstrip(b"\r\n") != b"ply":
        raise ValueError(f"{file!r} is not a PLY file: it does not start with the line 'ply'")
    fmt = None
    elements: list[_Element] = []
    while True:
        raw = fh.readline()
        if not raw:
            raise ValueError(f"{file!r}: the PLY header ends without an 'end_header' line")
        try:
            words = raw.decode("ascii").split()
        except UnicodeDecodeError:
            raise ValueError(
                f"{file!r}: the PLY header holds a non-ASCII line {raw[:40]!r}"
            ) from None
        if not words or words[0] in ("comment", "obj_info"):
            continue
        key = words[0]
        if key == "end_header":
            break
        if key == "format":
            if len(words) != 3 or words[1] not in _BYTE_ORDER:
                raise ValueError(
                    f"{file!r}: unknown PLY format line {raw.strip()!r} (expected 'format ascii | "
                    "binary_little_endian | binary_big_endian 1.0')"
                )
            fmt = words[1]
        elif key == "element":
            if len(words) != 3 or not words[2].isdigit():
                raise ValueError(f"{file!r}: bad PLY element line {raw.strip()!r}")
            elements.append(_Element(words[1], int(words[2]), []))
        elif key == "property":
            if not elements:
                raise ValueError(f"{file!r}: PLY property {raw.strip()!r} before any element")
            if len(words) == 5 and words[1] == "list":
                types: tuple[str, ...] = (words[2], words[3])
                prop: tuple[str, Any] = (words[4], types)
            elif len(words) == 3:
                types = (words[1],)
                prop = (words[2], words[1])
            else:
                raise ValueError(f"{file!r}: bad PLY property line {raw.strip()!r}")
            for t in types:
                if t not in _PLY_TYPES:
                    raise ValueError(
                        f"{file!r}: unknown PLY property type {t!r} in {raw.strip()!r}"
                    )
            elements[-1].properties.append(prop)
        else:
            raise ValueError(f"{file!r}: unknown PLY header keyword {key!r}")
    if fmt is None:
        raise ValueError(f"{file!r}: the PLY header has no 'format' line")
    return fmt, elements


def _truncated(file: str, element: _Element, done: int) -> ValueError:
    return ValueError(
        f"{file!r} is truncated: element {element.name!r} declares {element.count} rows, "
        f"the file ends after {done}"
    )


def _min_row_size(element: _Element) -> int:
    """Bytes of one binary row, counting each list as its length field only."""
    return sum(
        np.dtype(_PLY_TYPES[t[0] if isinstance(t, tuple) else t]).itemsize
        for _, t in element.properties
    )


def _check_room(fh: BinaryIO, file: str, element: _Element) -> None:
    """Refuse (before allocating) an element whose declared rows cannot fit in the file."""
    size = _min_row_size(element)
    left = os.fstat(fh.fileno()).st_size - fh.tell()
    if size and element.count * size > left:
        raise _truncated(file, element, left // size)


def _skip_binary(fh: BinaryIO, file: str, element: _Element, order: str) -> None:
    """Read past a binary element (row by row when it has list properties)."""
    _check_room(fh, file, element)
    if not element.has_lists:
        fh.seek(_min_row_size(element) * element.count, os.SEEK_CUR)
        return
    for row in range(element.count):
        for _, t in element.properties:
            if isinstance(t, tuple):
                count_type = np.dtype(order + _PLY_TYPES[t[0]])
                raw = fh.read(count_type.itemsize)
                if len(raw) < count_type.itemsize:
                    raise _truncated(file, element, row)
                n = int(np.frombuffer(raw, dtype=count_type)[0])
                size = n * np.dtype(_PLY_TYPES[t[1]]).itemsize
            else:
                size = np.dtype(_PLY_TYPES[t]).itemsize
            if len(fh.read(size)) < size:
                raise _truncated(file, element, row)


def _vertex_columns(file: str, vertex: _Element) -> tuple[list[int], list[int] | None]:
    """Positions of x, y, z (and red, green, blue) among the vertex properties."""
    names = [name for name, _ in vertex.properties]
    types = dict(vertex.properties)
    missing = [a for a in "xyz" if a not in names]
    if missing:
        raise ValueError(f"{file!r}: the PLY vertex element has no property {missing[0]!r}")
    for a in "xyz":
        if isinstance(types[a], tuple):
            raise ValueError(f"{file!r}: the PLY vertex property {a!r} is a list, not a scalar")
    xyz = [names.index(a) for a in "xyz"]
    if not all(c in names for c in _COLORS):
        return xyz, None
    for c in _COLORS:
        if types[c] not in ("uchar", "uint8"):
            raise ValueError(
                f"{file!r}: the PLY vertex property {c!r} must be uchar, got {types[c]!r}"
            )
    return xyz, [names.index(c) for c in _COLORS]


def _read_vertex_ascii(fh: BinaryIO, file: str, vertex: _Element) -> NDArray[np.float64]:
    """The vertex rows of an ASCII file as float64 (n, n_properties); no list properties."""
    n_prop = len(vertex.properties)
    lines = list(itertools.islice(fh, vertex.count))
    if len(lines) < vertex.count:
        raise _truncated(file, vertex, len(lines))
    rows = [line.split() for line in lines]
    for k, row in enumerate(rows):
        if len(row) != n_prop:
            raise ValueError(
                f"{file!r}: the PLY vertex rows must hold {n_prop} values each, row {k} holds "
                f"{len(row)}"
            )
    try:
        return np.array(rows, dtype=np.float64).reshape(vertex.count, n_prop)
    except ValueError:
        raise ValueError(f"{file!r}: the PLY vertex rows hold a non-numeric value") from None


def read_ply(path: str | os.PathLike[str]) -> PointCloud:
    """Read the vertices (``x, y, z`` and optional ``red, green, blue``) of a PLY file.

    Parameters
    ----------
    path : str or os.PathLike
        A PLY file: ``format ascii``, ``binary_little_endian`` or ``binary_big_endian``.

    Returns
    -------
    PointCloud
        ``points`` (N, 3) float64 and ``colors`` (N, 3) uint8 or None, N from the header's
        ``element vertex N``.

    Raises
    ------
    TypeError
        If ``path`` is not a str or os.PathLike.
    ValueError
        Naming the file, if it is not PLY (no ``ply`` first line, no ``end_header``, unknown
        format, keyword or property type), has no ``vertex`` element with scalar ``x, y, z``,
        has ``red, green, blue`` that are not ``uchar``, or ends before all vertex rows.

    Notes
    -----
    Elements before ``vertex`` are read past (in ASCII one line per row, in binary by their
    declared types, list lengths included); other vertex properties are ignored; elements
    after ``vertex`` are not read, so a file truncated after its vertices reads fine. Vertex
    elements with list properties are supported in binary files only.

    Examples
    --------
    >>> import os, tempfile
    >>> from globalmatch.io import read_ply
    >>> path = os.path.join(tempfile.mkdtemp(), "tri.ply")
    >>> with open(path, "w") as fh:
    ...     _ = fh.write("ply\\nformat ascii 1.0\\nelement vertex 3\\nproperty float x\\n"
    ...                  "property float y\\nproperty float z\\nelement face 1\\n"
    ...                  "property list uchar int vertex_indices\\nend_header\\n"
    ...                  "0 0 0\\n1 0 0\\n0 1 0\\n3 0 1 2\\n")
    >>> read_ply(path).points
    array([[0., 0., 0.],
           [1., 0., 0.],
           [0., 1., 0.]])
    """
    file = _v.as_file_path(path, "path")
    with open(file, "rb") as fh:
        fmt, elements = _parse_header(fh, file)
        names = [e.name for e in elements]
        if "vertex" not in names:
            raise ValueError(f"{file!r}: the PLY file has no 'vertex' element")
        vertex = elements[names.index("vertex")]
        xyz, rgb = _vertex_columns(file, vertex)
        order = _BYTE_ORDER[fmt]
        for element in elements[: names.index("vertex")]:
            if fmt == "ascii":
                skipped = sum(1 for _ in itertools.islice(fh, element.count))
                if skipped < element.count:
                    raise _truncated(file, element, skipped)
            else:
                _skip_binary(fh, file, element, order)

        if fmt == "ascii":
            if vertex.has_lists:
                raise ValueError(
                    f"{file!r}: ASCII PLY vertex elements with list properties are not supported"
                )
            table = _read_vertex_ascii(fh, file, vertex)
            points = np.ascontiguousarray(table[:, xyz])
            colors = None
            if rgb is not None:
                values = table[:, rgb]
                if values.size and (values.min() < 0 or values.max() > 255):
                    raise ValueError(f"{file!r}: PLY vertex colours must lie in [0, 255]")
                colors = values.astype(np.uint8)
            return PointCloud(points, colors)

        _check_room(fh, file, vertex)
        if vertex.has_lists:
            return _read_vertex_binary_lists(fh, file, vertex, order, xyz, rgb)
        dtype = np.dtype(
            [(f"p{k}", order + _PLY_TYPES[t]) for k, (_, t) in enumerate(vertex.properties)]
        )
        raw = fh.read(dtype.itemsize * vertex.count)
        if len(raw) < dtype.itemsize * vertex.count:
            raise _truncated(file, vertex, len(raw) // dtype.itemsize)
        data = np.frombuffer(raw, dtype=dtype, count=vertex.count)
        points = np.column_stack([data[f"p{k}"].astype(np.float64) for k in xyz]).reshape(-1, 3)
        colors = None
        if rgb is not None:
            colors = np.column_stack([data[f"p{k}"] for k in rgb]).reshape(-1, 3).astype(np.uint8)
        return PointCloud(np.ascontiguousarray(points), colors)


def _read_vertex_binary_lists(
    fh: BinaryIO,
    file: str,
    vertex: _Element,
    order: str,
    xyz: list[int],
    rgb: list[int] | None,
) -> PointCloud:
    """Binary vertex rows that also carry list properties: parsed one row at a time."""
    wanted = xyz + (rgb or [])
    out = np.empty((vertex.count, len(wanted)), dtype=np.float64)
    for row in range(vertex.count):
        values: list[float] = []
        for _, t in vertex.properties:
            if isinstance(t, tuple):
                count_type = np.dtype(order + _PLY_TYPES[t[0]])
                raw = fh.read(count_type.itemsize)
                if len(raw) < count_type.itemsize:
                    raise _truncated(file, vertex, row)
                size = (
                    int(np.frombuffer(raw, dtype=count_type)[0])
                    * np.dtype(_PLY_TYPES[t[1]]).itemsize
                )
                if len(fh.read(size)) < size:
                    raise _truncated(file, vertex, row)
                values.append(float("nan"))
            else:
                item = np.dtype(order + _PLY_TYPES[t])
                raw = fh.read(item.itemsize)
                if len(raw) < item.itemsize:
                    raise _truncated(file, vertex, row)
                values.append(float(np.frombuffer(raw, dtype=item)[0]))
        out[row] = [values[k] for k in wanted]
    colors = None if rgb is None else out[:, 3:].astype(np.uint8)
    return PointCloud(np.ascontiguousarray(out[:, :3]), colors)
