"""PLY point clouds: round trips, files written by other routes, and bad files.

Oracles: bytes laid out by hand after the PLY spec (``struct`` with explicit byte order), an
independent parse of what write_ply wrote, and the Stanford bunny scan bun000.ply (its header
declares the vertex count; its vertex lines are parsed here with plain numpy).
"""

from __future__ import annotations

import os
import re
import struct
from pathlib import Path

import numpy as np
import pytest

import globalmatch as gm
from globalmatch.io import PointCloud, read_ply, write_ply


def data_root() -> Path:
    env = os.environ.get("GLOBALMATCH_DATA")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[1].parent / "shared" / "data"


BUNNY = data_root() / "stanford_bunny_scans" / "bun000.ply"


def write_bytes(tmp_path, data: bytes, name="f.ply") -> Path:
    path = tmp_path / name
    path.write_bytes(data)
    return path


def split_header(data: bytes) -> tuple[list[str], bytes]:
    head, body = data.split(b"end_header\n", 1)
    return head.decode("ascii").splitlines(), body


# --------------------------------------------------------------------------------------------
# round trips


@pytest.mark.parametrize("fmt", ["ascii", "binary_little_endian"])
@pytest.mark.parametrize("with_colors", [False, True])
def test_round_trip(tmp_path, rng, fmt, with_colors):
    pts = rng.normal(size=(50, 3)) * 10.0 ** rng.integers(-8, 8, (50, 1))
    colors = rng.integers(0, 256, (50, 3)) if with_colors else None
    path = tmp_path / "cloud.ply"
    write_ply(path, pts, colors=colors, format=fmt)
    cloud = read_ply(path)
    assert isinstance(cloud, PointCloud)
    assert cloud.points.dtype == np.float64 and cloud.points.shape == (50, 3)
    np.testing.assert_array_equal(cloud.points, pts)  # exact: double, shortest repr in ASCII
    if with_colors:
        assert cloud.colors.dtype == np.uint8
        np.testing.assert_array_equal(cloud.colors, colors)
    else:
        assert cloud.colors is None
    assert repr(cloud) == f"PointCloud(n_points=50, colors={with_colors})"


@pytest.mark.parametrize("fmt", ["ascii", "binary_little_endian"])
def test_round_trip_empty_cloud_and_str_path(tmp_path, fmt):
    path = str(tmp_path / "empty.ply")
    write_ply(path, np.zeros((0, 3)), format=fmt)
    cloud = read_ply(path)
    assert cloud.points.shape == (0, 3) and cloud.colors is None


def test_written_files_follow_the_spec(tmp_path, rng):
    # parse what write_ply wrote without read_ply: header lines, then the body by hand
    pts = rng.normal(size=(4, 3))
    colors = rng.integers(0, 256, (4, 3))
    write_ply(tmp_path / "b.ply", pts, colors=colors)  # default: binary little endian
    header, body = split_header((tmp_path / "b.ply").read_bytes())
    assert header[0] == "ply" and header[1] == "format binary_little_endian 1.0"
    assert [h for h in header if not h.startswith("comment")][2:] == [
        "element vertex 4",
        "property double x",
        "property double y",
        "property double z",
        "property uchar red",
        "property uchar green",
        "property uchar blue",
    ]
    assert len(body) == 4 * (3 * 8 + 3)
    for k in range(4):
        row = struct.unpack_from("<dddBBB", body, k * 27)
        assert list(row[:3]) == pts[k].tolist() and list(row[3:]) == colors[k].tolist()

    write_ply(tmp_path / "a.ply", pts, format="ascii")
    header, body = split_header((tmp_path / "a.ply").read_bytes())
    assert header[1] == "format ascii 1.0" and "element vertex 4" in header
    rows = [[float(v) for v in line.split()] for line in body.decode("ascii").splitlines()]
    assert rows == pts.tolist()


# --------------------------------------------------------------------------------------------
# files written by other routes


def test_read_hand_written_big_endian_with_other_elements(tmp_path):
    # a face element (list property) BEFORE the vertices, an extra vertex property between
    # y and z, colours, and an element after the vertices (not read)
    header = (
        b"ply\n"
        b"format binary_big_endian 1.0\n"
        b"comment made by hand\n"
        b"obj_info anything\n"
        b"element face 2\n"
        b"property list uchar int vertex_indices\n"
        b"property float quality\n"
        b"element vertex 3\n"
        b"property float x\n"
        b"property float y\n"
        b"property float confidence\n"
        b"property float z\n"
        b"property uchar red\n"
        b"property uchar green\n"
        b"property uchar blue\n"
        b"element edge 1\n"
        b"property int vertex1\n"
        b"property int vertex2\n"
        b"end_header\n"
    )
    faces = struct.pack(">B3if", 3, 0, 1, 2, 0.5) + struct.pack(">B4if", 4, 0, 1, 2, 0, 0.25)
    verts = b"".join(
        struct.pack(">ffffBBB", *v)
        for v in [
            (1.5, -2.0, 0.9, 3.25, 10, 20, 30),
            (0, 0, 0, 0, 0, 0, 0),
            (-1, 1, 9, 2, 255, 1, 2),
        ]
    )
    edges = struct.pack(">ii", 0, 1)
    path = write_bytes(tmp_path, header + faces + verts + edges)
    cloud = read_ply(path)
    assert cloud.points.tolist() == [[1.5, -2.0, 3.25], [0, 0, 0], [-1, 1, 2]]
    assert cloud.colors.tolist() == [[10, 20, 30], [0, 0, 0], [255, 1, 2]]


def test_read_hand_written_little_endian_sized_type_names(tmp_path):
    header = (
        b"ply\r\nformat binary_little_endian 1.0\r\nelement vertex 2\r\n"
        b"property int16 x\r\nproperty uint8 flag\r\nproperty int32 y\r\nproperty float64 z\r\n"
        b"end_header\n"
    )
    body = struct.pack("<hBid", -7, 1, 70000, 0.125) + struct.pack("<hBid", 3, 0, -2, 1e300)
    cloud = read_ply(write_bytes(tmp_path, header + body))
    assert cloud.points.tolist() == [[-7, 70000, 0.125], [3, -2, 1e300]]
    assert cloud.colors is None


def test_read_binary_vertex_element_with_a_list_property(tmp_path):
    header = (
        b"ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty float x\n"
        b"property list uchar short tags\nproperty float y\nproperty float z\nend_header\n"
    )
    body = struct.pack("<fB2hff", 1, 2, 5, 6, 2, 3) + struct.pack("<fBff", 4, 0, 5, 6)
    cloud = read_ply(write_bytes(tmp_path, header + body))
    assert cloud.points.tolist() == [[1, 2, 3], [4, 5, 6]]


def test_read_ascii_skips_elements_before_the_vertices(tmp_path):
    text = (
        "ply\nformat ascii 1.0\nelement camera 1\nproperty float view_px\nproperty float view_py\n"
        "element vertex 2\nproperty double x\nproperty double y\nproperty double z\n"
        "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n"
        "0.5 0.25\n"
        "1 2 3 4 5 6\n"
        "-1e-3 2.5e2 0 255 0 7\n"
    )
    cloud = read_ply(write_bytes(tmp_path, text.encode()))
    assert cloud.points.tolist() == [[1, 2, 3], [-1e-3, 250, 0]]
    assert cloud.colors.tolist() == [[4, 5, 6], [255, 0, 7]]


@pytest.mark.skipif(not BUNNY.is_file(), reason=f"Stanford bunny scan not found at {BUNNY}")
def test_read_stanford_bunny_scan():
    data = BUNNY.read_bytes()
    head, body = data.split(b"end_header\n", 1)
    declared = int(re.search(rb"^element vertex (\d+)$", head, re.M).group(1))
    assert declared == 40256  # SOURCE.md says so too
    cloud = read_ply(BUNNY)
    assert cloud.points.shape == (declared, 3) and cloud.colors is None
    lines = body.split(b"\n")
    first = np.array(lines[0].split(), dtype=float)
    last = np.array(lines[declared - 1].split(), dtype=float)
    np.testing.assert_allclose(cloud.points[0], first, rtol=0, atol=0)
    np.testing.assert_allclose(cloud.points[-1], last, rtol=0, atol=0)
    extent = np.ptp(cloud.points, axis=0)
    assert 0.05 < extent.max() < 0.3  # metres: the bunny is about 0.15 m


def test_lazy_submodule():
    assert gm.io.read_ply is read_ply


# --------------------------------------------------------------------------------------------
# bad files: one test per message, each naming the file


HEAD = b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
XYZ = HEAD + b"property float z\nend_header\n"
BIN = b"ply\nformat binary_little_endian 1.0\nelement vertex 2\n" + XYZ.split(b"2\n", 1)[1]


@pytest.mark.parametrize(
    ("data", "pattern"),
    [
        (b"", r"is not a PLY file"),
        (b"\x89PNG\r\n\x1a\n" + bytes(range(256)), r"is not a PLY file"),
        (b"solid cube\nfacet normal 0 0 1\n", r"is not a PLY file"),
        (HEAD, r"header ends without an 'end_header' line"),
        (b"ply\nelement vertex 0\nproperty float x\nend_header\n", r"has no 'format' line"),
        (b"ply\nformat binary 1.0\nend_header\n", r"unknown PLY format line"),
        (b"ply\nformat ascii 1.0\nvertices 3\nend_header\n", r"unknown PLY header keyword"),
        (b"ply\nformat ascii 1.0\nelement vertex -1\nend_header\n", r"bad PLY element line"),
        (b"ply\nformat ascii 1.0\nelement vertex 1\nproperty x\nend_header\n", r"bad PLY property"),
        (b"ply\nformat ascii 1.0\nproperty float x\nend_header\n", r"before any element"),
        (HEAD + b"property float128 z\nend_header\n", r"unknown PLY property type 'float128'"),
        (b"ply\nformat ascii 1.0\n\xff\xfe\nend_header\n", r"non-ASCII line"),
        (b"ply\nformat ascii 1.0\nelement face 0\nend_header\n", r"has no 'vertex' element"),
        (HEAD + b"end_header\n0 0\n1 1\n", r"vertex element has no property 'z'"),
        (HEAD + b"property list uchar float z\nend_header\n", r"'z' is a list"),
        (
            XYZ.replace(
                b"end_header",
                b"property float red\nproperty float green\nproperty float blue\nend_header",
            ),
            r"'red' must be uchar",
        ),
        (XYZ + b"0 0 0\n", r"truncated: element 'vertex' declares 2 rows, the file ends after 1"),
        (XYZ + b"0 0 0\n1 1\n", r"must hold 3 values each, row 1 holds 2"),
        (XYZ + b"0 0\n1 1 1 1\n", r"must hold 3 values each, row 0 holds 2"),
        (XYZ + b"0 0 0\n1 one 1\n", r"non-numeric value"),
        (BIN + struct.pack("<4f", 0, 0, 0, 1), r"truncated: element 'vertex' .* ends after 1"),
        (
            BIN.replace(b"vertex 2", b"vertex 99999999999999") + bytes(24),
            r"truncated: element 'vertex' declares 99999999999999 rows, the file ends after 2",
        ),
        (
            b"ply\nformat binary_big_endian 1.0\nelement range_grid 999999999999\n"
            b"property list uchar int v\n" + BIN.split(b"1.0\n", 1)[1] + bytes(40),
            r"truncated: element 'range_grid' declares 999999999999 rows",
        ),
        (
            b"ply\nformat binary_little_endian 1.0\nelement face 2\nproperty list uchar int v\n"
            + BIN.split(b"1.0\n", 1)[1]
            + struct.pack("<B3i", 3, 0, 1, 2),
            r"truncated: element 'face' declares 2 rows, the file ends after 1",
        ),
        (
            b"ply\nformat ascii 1.0\nelement face 3\nproperty list uchar int v\n"
            + XYZ.split(b"1.0\n", 1)[1]
            + b"3 0 1 2\n",
            r"truncated: element 'face' declares 3 rows",
        ),
        (
            HEAD + b"property float z\nproperty list uchar int n\nend_header\n0 0 0 0\n",
            r"ASCII PLY vertex elements with list properties are not supported",
        ),
        (
            XYZ.replace(
                b"end_header",
                b"property uchar red\nproperty uchar green\nproperty uchar blue\nend_header",
            )
            + b"0 0 0 1 2 3\n0 0 0 1 2 300\n",
            r"colours must lie in \[0, 255\]",
        ),
    ],
)
def test_read_bad_file(tmp_path, data, pattern):
    path = write_bytes(tmp_path, data, "bad.ply")
    with pytest.raises(ValueError, match=pattern) as info:
        read_ply(path)
    assert "bad.ply" in str(info.value)  # the message names the file


def test_read_bad_path_type(tmp_path):
    with pytest.raises(TypeError, match=r"`path` must be a str or os.PathLike, got int"):
        read_ply(3)
    with pytest.raises(FileNotFoundError):
        read_ply(tmp_path / "missing.ply")


@pytest.mark.parametrize(
    ("kwargs", "exc", "pattern"),
    [
        ({"path": b"x.ply"}, TypeError, r"`path` must be a str or os.PathLike, got bytes"),
        ({"points": np.zeros((3, 2))}, ValueError, r"`points` must have shape \(N, 3\)"),
        ({"points": np.zeros(3)}, ValueError, r"`points` must be 2-D"),
        ({"points": [[0, 0, np.nan]]}, ValueError, r"`points` must be finite"),
        ({"points": [["a", "b", "c"]]}, TypeError, r"`points` must hold real numbers"),
        ({"colors": np.zeros((2, 3))}, TypeError, r"`colors` must hold integers in \[0, 255\]"),
        ({"colors": np.zeros((1, 3), dtype=int)}, ValueError, r"`colors` must have shape \(2, 3\)"),
        ({"colors": [[0, 0, 256], [0, 0, 0]]}, ValueError, r"`colors` must lie in \[0, 255\]"),
        ({"format": "binary_big_endian"}, ValueError, r"`format` must be one of 'ascii', "),
    ],
)
def test_write_bad_input(tmp_path, kwargs, exc, pattern):
    args = {"path": tmp_path / "out.ply", "points": np.zeros((2, 3))} | kwargs
    path, points = args.pop("path"), args.pop("points")
    with pytest.raises(exc, match=pattern):
        write_ply(path, points, **args)
    assert not (tmp_path / "out.ply").exists()  # nothing written on bad input
