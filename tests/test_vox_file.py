"""The .vox file: exact round trips, the paper's packed layout, and damage that is always detected."""

import numpy as np
import pytest

import voxelizer
from voxelizer import fileformat
from voxelizer.errors import InputFileError, VoxFileError
from voxelizer.grid import GridSpec, VoxelGrid


def random_grid(shape=(5, 7, 13), seed=0) -> VoxelGrid:
    rng = np.random.default_rng(seed)
    boundary = rng.random(shape) < 0.3
    interior = (rng.random(shape) < 0.4) & ~boundary
    return VoxelGrid(GridSpec(shape, (-1.0, 0.5, 2.0), 0.125), boundary, interior, {"method": "test"})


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

    monkeypatch.setattr(fileformat.os, "replace", broken_replace)
    with pytest.raises(OSError):
        voxelizer.save(random_grid(), target)
    assert list(tmp_path.iterdir()) == []


def test_atomic_writes_get_the_mode_a_plain_open_would(tmp_path, monkeypatch):
    """Temporary files are 0o600; the renamed result must follow the umask like any other file (a shared cache).
    The umask is read once at import (reading it means setting it), so the test sets what was read."""
    import stat

    for umask, mode in ((0o022, 0o644), (0o027, 0o640)):
        monkeypatch.setattr(fileformat, "_UMASK", umask)
        fileformat.write_atomic(tmp_path / f"{umask:o}.bin", b"x")
        assert stat.S_IMODE((tmp_path / f"{umask:o}.bin").stat().st_mode) == mode
