"""The .vox file: exact round trips, the paper's packed layout, the labels plane, old versions still read, and
damage that is always detected."""

import hashlib
import re
import json
import struct
from pathlib import Path

import numpy as np
import pytest
import zstandard

import voxelizer
from foundation import files
from foundation.errors import InputFileError, VoxFileError
from voxelizer import fileformat
from voxelizer.grid import GridSpec, VoxelGrid

FORMAT1_FILE = Path(__file__).parent / "data" / "vox" / "format1.vox"  # written by the format-1 writer (SOURCES.md)


def random_grid(shape=(5, 7, 13), seed=0) -> VoxelGrid:
    rng = np.random.default_rng(seed)
    boundary = rng.random(shape) < 0.3
    interior = (rng.random(shape) < 0.4) & ~boundary
    return VoxelGrid(GridSpec(shape, (-1.0, 0.5, 2.0), 0.125), boundary, interior, {"method": "test"})


def labelled_grid(label_count=3, seed=0) -> VoxelGrid:
    """random_grid with a random label in 1..label_count on every solid voxel but a few (left at 0)."""
    grid = random_grid(seed=seed)
    rng = np.random.default_rng(seed + 1)
    labels = rng.integers(1, label_count + 1, size=grid.shape).astype(np.uint8)
    labels[~grid.solid() | (rng.random(grid.shape) < 0.05)] = 0
    return VoxelGrid(grid.spec, grid.boundary, grid.interior, dict(grid.meta, label_count=label_count), labels)


def with_version(data: bytes, version: int) -> bytes:
    """`data` with another format version in its prefix and a checksum that matches again."""
    body = bytearray(data[:-32])
    struct.pack_into("<I", body, 8, version)
    return bytes(body) + hashlib.sha256(body).digest()


def test_round_trip_is_exact(tmp_path):
    grid = random_grid()
    voxelizer.save(grid, tmp_path / "g.vox")
    back = voxelizer.load(tmp_path / "g.vox")
    assert back.shape == grid.shape and back.origin == grid.origin and back.voxel_size == grid.voxel_size
    assert np.array_equal(back.boundary, grid.boundary)
    assert np.array_equal(back.solid(), grid.boundary | grid.interior)
    assert back.boundary.dtype == np.bool_


def test_planes_use_the_papers_layout():
    shape = (2, 3, 13)  # nz not a multiple of 8
    plane = np.zeros(shape, bool)
    plane[1, 2, 9] = True  # byte 1 of column (1, 2), bit 1
    raw = fileformat.pack_bits(plane)
    assert len(raw) == 2 * 3 * 2  # nx · ny · ceil(nz / 8)
    column = (1 * 3 + 2) * 2
    assert raw[column + 1] == 0b10 and sum(raw) == 0b10
    assert np.array_equal(fileformat.unpack_bits(raw, shape), plane)


@pytest.mark.parametrize("where", ["magic", "header", "payload", "checksum"])
def test_a_flipped_byte_is_detected(tmp_path, where):
    data = bytearray(fileformat.encode(random_grid()))
    header_len = int.from_bytes(data[12:16], "little")
    position = {"magic": 2, "header": 20, "payload": 16 + header_len + 5, "checksum": len(data) - 3}[where]
    data[position] ^= 0x10
    (tmp_path / "bad.vox").write_bytes(bytes(data))
    with pytest.raises(VoxFileError):
        voxelizer.load(tmp_path / "bad.vox")


def test_a_truncated_file_is_detected(tmp_path):
    data = fileformat.encode(random_grid())
    for cut in (10, len(data) // 2, len(data) - 1):
        (tmp_path / "cut.vox").write_bytes(data[:cut])
        with pytest.raises(VoxFileError):
            voxelizer.load(tmp_path / "cut.vox")


def test_missing_file_is_an_input_error(tmp_path):
    with pytest.raises(InputFileError, match="no such file"):
        voxelizer.load(tmp_path / "absent.vox")


def test_save_leaves_no_partial_file_on_failure(tmp_path, monkeypatch):
    target = tmp_path / "g.vox"

    def broken_replace(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(files.os, "replace", broken_replace)
    with pytest.raises(OSError):
        voxelizer.save(random_grid(), target)
    assert list(tmp_path.iterdir()) == []


def test_atomic_writes_get_the_mode_a_plain_open_would(tmp_path, monkeypatch):
    """Temporary files are 0o600; the renamed result must follow the umask like any other file (a shared cache).
    The umask is read once at import (reading it means setting it), so the test sets what was read."""
    import stat

    for umask, mode in ((0o022, 0o644), (0o027, 0o640)):
        monkeypatch.setattr(files, "_UMASK", umask)
        files.write_atomic(tmp_path / f"{umask:o}.bin", b"x")
        assert stat.S_IMODE((tmp_path / f"{umask:o}.bin").stat().st_mode) == mode


def test_labels_round_trip_exactly(tmp_path):
    grid = labelled_grid()
    voxelizer.save(grid, tmp_path / "g.vox")
    back = voxelizer.load(tmp_path / "g.vox")
    assert back.labels.dtype == np.uint8 and np.array_equal(back.labels, grid.labels)
    assert set(np.unique(back.labels)) == {0, 1, 2, 3}
    assert back.meta["label_count"] == 3
    header = fileformat.read_header(tmp_path / "g.vox")
    assert header["format_version"] == fileformat.FORMAT_VERSION == 2
    assert [(p["name"], p["encoding"]) for p in header["planes"]] == [
        ("boundary", "bits"), ("interior", "bits"), ("labels", "uint8")]
    assert header["planes"][2]["raw_bytes"] == 5 * 7 * 13  # one byte per voxel, not bit-packed


def test_labels_plane_is_c_order_bytes():
    grid = labelled_grid()
    data = fileformat.encode(grid)
    header_len = int.from_bytes(data[12:16], "little")
    planes = json.loads(data[16:16 + header_len])["planes"]
    offset = 16 + header_len + planes[0]["stored_bytes"] + planes[1]["stored_bytes"]
    raw = zstandard.ZstdDecompressor().decompress(data[offset:offset + planes[2]["stored_bytes"]])
    assert raw == grid.labels.tobytes(order="C")


def test_a_grid_without_labels_writes_a_zero_plane():
    back = fileformat.decode(fileformat.encode(random_grid()))
    assert back.meta["label_count"] == 0
    assert back.labels is not None and not back.labels.any()


def test_a_format_1_file_still_reads_with_no_labels():
    grid = voxelizer.load(FORMAT1_FILE)
    made_from = random_grid()
    assert grid.labels is None
    assert grid.shape == made_from.shape and grid.origin == made_from.origin
    assert np.array_equal(grid.boundary, made_from.boundary) and np.array_equal(grid.interior, made_from.interior)
    assert fileformat.read_header(FORMAT1_FILE)["format_version"] == 1


def test_a_format_1_grid_saves_as_format_2(tmp_path):
    voxelizer.save(voxelizer.load(FORMAT1_FILE), tmp_path / "new.vox")
    back = voxelizer.load(tmp_path / "new.vox")
    assert fileformat.read_header(tmp_path / "new.vox")["format_version"] == 2
    assert np.array_equal(back.solid(), random_grid().solid()) and back.meta["label_count"] == 0


@pytest.mark.parametrize("version", [0, 3, 1000])
def test_unknown_versions_are_refused(version):
    data = with_version(fileformat.encode(labelled_grid()), version)
    with pytest.raises(VoxFileError, match=f"version {version};"):
        fileformat.decode(data)


def test_a_format_2_file_without_its_labels_plane_is_refused():
    """Version 1's layout under a version-2 prefix: the checksum holds, the contents do not."""
    data = with_version(FORMAT1_FILE.read_bytes(), 2)
    with pytest.raises(VoxFileError, match="header: planes: expected one entry each for boundary, interior, labels"):
        fileformat.decode(data)


def test_labels_on_free_voxels_are_refused():
    grid = labelled_grid()
    labels = grid.labels.copy()
    labels[~grid.solid()] = 1
    bad = VoxelGrid(grid.spec, grid.boundary, grid.interior, grid.meta, labels)
    with pytest.raises(ValueError, match="free voxels"):
        fileformat.encode(bad)
    packed = {"boundary": fileformat.pack_bits(grid.boundary), "interior": fileformat.pack_bits(grid.interior),
              "labels": labels.tobytes()}  # encode_packed trusts the device's planes: the reader still checks
    with pytest.raises(VoxFileError, match="free voxels"):
        fileformat.decode(fileformat.encode_packed(grid.spec, grid.meta, packed))


def test_labels_above_label_count_are_refused():
    grid = labelled_grid(label_count=3)
    with pytest.raises(ValueError, match="label_count"):
        fileformat.encode(VoxelGrid(grid.spec, grid.boundary, grid.interior, dict(grid.meta, label_count=2),
                                    grid.labels))


def test_labels_must_be_uint8_of_the_grid_shape():
    grid = random_grid()
    for labels in (np.zeros(grid.shape, np.int32), np.zeros((5, 7, 12), np.uint8)):
        with pytest.raises(ValueError, match="uint8"):
            VoxelGrid(grid.spec, grid.boundary, grid.interior, {}, labels)


def with_header(data: bytes, change) -> bytes:
    """`data` with its header JSON passed through change(header), which edits the dict in place (returning None)
    or returns what to write instead (any JSON value, or raw bytes); the prefix's length and the checksum are made
    to match again: a well-formed file describing an impossible grid."""
    header_len = struct.unpack_from("<I", data, 12)[0]
    header = json.loads(data[16:16 + header_len])
    new = change(header)
    text = new if isinstance(new, bytes) else json.dumps(header if new is None else new).encode()
    body = data[:12] + struct.pack("<I", len(text)) + text + data[16 + header_len:-32]
    return body + hashlib.sha256(body).digest()


def _drop(key):
    def change(h):
        del h[key]
    return change


def _set(key, value):
    def change(h):
        h[key] = value
    return change


@pytest.mark.parametrize("change, named", [
    (_set("shape", [-4, 8, 8]), "header: shape [-4, 8, 8]: expected three positive integers"),
    (_set("shape", [400000, 400000, 400000]), "raw_bytes"),
    (_set("shape", [8, 8]), "header: shape"),
    (_set("voxel_size", 0), "header: voxel_size 0: expected a finite number > 0"),
    (_set("voxel_size", -1.0), "header: voxel_size"),
    (_set("voxel_size", "0.1"), "header: voxel_size"),
    (_set("origin", [0.0, None, 0.0]), "header: origin"),
    (_drop("origin"), "header: origin None"),
    (_drop("planes"), "header: planes"),
    (lambda h: h["planes"][0].update(name="bogus"), "header: planes: expected one entry each"),
    (lambda h: h["planes"][0].update(stored_bytes=h["planes"][0]["stored_bytes"] + 1), "stored_bytes add up"),
    (_set("label_count", 300), "header: label_count 300"),
    (lambda h: [1, 2, 3], "header: a list, expected a JSON object"),
    (lambda h: "a string", "header: a str, expected a JSON object"),
    (lambda h: b"\xff\xfe not utf-8", "header: not UTF-8 JSON"),
])
def test_a_header_that_describes_an_impossible_grid_is_refused_naming_the_field(tmp_path, change, named):
    """Issue 16's harness: such files passed `voxelize info` (exit 0) and crashed decode with KeyError, TypeError,
    JSONDecodeError, UnicodeDecodeError. Every field is checked against the payload before use: exit 7."""
    data = with_header(fileformat.encode(random_grid()), change)
    with pytest.raises(VoxFileError, match=re.escape(named)) as caught:
        fileformat.decode(data)
    assert caught.value.exit_code == 7
    path = tmp_path / "bad.vox"
    path.write_bytes(data)
    with pytest.raises(VoxFileError, match=re.escape(named)):
        fileformat.read_header(path)  # `voxelize info`'s reader


def test_the_header_rewriter_changes_nothing_it_is_not_asked_to():
    grid = random_grid()
    again = fileformat.decode(with_header(fileformat.encode(grid), lambda h: None))
    assert np.array_equal(again.boundary, grid.boundary) and np.array_equal(again.interior, grid.interior)


def test_the_solid_plane_packed_for_the_device_is_the_files_planes_or_ed(tmp_path):
    # issue 20: the simulator takes the solid plane packed, straight from the file's two packed planes (no unpack
    # and repack); nz = 11 pads each column's last byte, which must stay zero in both
    grid = random_grid((5, 7, 11))
    voxelizer.save(grid, tmp_path / "g.vox")
    read = voxelizer.load(tmp_path / "g.vox")
    expected = np.frombuffer(fileformat.pack_bits(grid.solid()), np.uint8)
    assert read.packed is not None, "a grid read from a file keeps its packed planes"
    assert np.array_equal(read.solid_packed(), expected)
    assert np.array_equal(grid.solid_packed(), expected), "a grid made in memory packs its solid() the same way"
