"""The .vox file: read and write, bit for bit as docs/vox-format.md describes.

    magic (8 bytes) | format version (u32 LE) | header length H (u32 LE) | header (H bytes, UTF-8 JSON)
    | boundary plane (zstd) | interior plane (zstd) | SHA-256 of every byte before it (32 bytes)

Each plane, before compression, is the paper's layout: nx·ny·ceil(nz/8) bytes, C order over (i, j, byte),
bits packed along z, least significant bit first (voxel k is bit k % 8 of byte k // 8).
"""

from __future__ import annotations

import hashlib
import json
import os
import struct
import tempfile
from pathlib import Path

import numpy as np
import zstandard

from .errors import InputFileError, VoxFileError
from .grid import GridSpec, VoxelGrid

MAGIC = b"VOXSPH\x1a\n"
FORMAT_VERSION = 1
PLANES = ("boundary", "interior")
ZSTD_LEVEL = 3  # level 3 packs a 512³ plane in tens of ms; higher levels gain little on bitplanes
_PREFIX = struct.Struct("<8sII")
_DIGEST_BYTES = 32


def pack_bits(plane: np.ndarray) -> bytes:
    """bool (nx, ny, nz) -> nx·ny·ceil(nz/8) bytes, bits along z, LSB first."""
    return np.packbits(plane.astype(bool, copy=False), axis=2, bitorder="little").tobytes()


def unpack_bits(raw: bytes, shape: tuple[int, int, int]) -> np.ndarray:
    """Inverse of pack_bits."""
    nx, ny, nz = shape
    packed = np.frombuffer(raw, dtype=np.uint8).reshape(nx, ny, (nz + 7) // 8)
    return np.unpackbits(packed, axis=2, count=nz, bitorder="little").astype(bool)


def encode(grid: VoxelGrid) -> bytes:
    """The file's bytes for `grid`."""
    packed = {"boundary": pack_bits(grid.boundary), "interior": pack_bits(grid.interior)}
    return encode_packed(grid.spec, grid.meta, packed)


def encode_packed(spec: GridSpec, meta: dict, packed: dict[str, bytes]) -> bytes:
    """The file's bytes from planes already packed along z (as the device packs them)."""
    compressor = zstandard.ZstdCompressor(level=ZSTD_LEVEL)
    blobs = [compressor.compress(packed[name]) for name in PLANES]
    header = dict(meta)
    header.update(
        shape=list(spec.shape),
        origin=list(spec.origin),
        voxel_size=spec.voxel_size,
        bit_order="z-packed, least significant bit first",
        codec="zstd",
        planes=[{"name": n, "raw_bytes": len(packed[n]), "stored_bytes": len(b)} for n, b in zip(PLANES, blobs)],
    )
    header_bytes = json.dumps(header, sort_keys=True).encode()
    body = _PREFIX.pack(MAGIC, FORMAT_VERSION, len(header_bytes)) + header_bytes + b"".join(blobs)
    return body + hashlib.sha256(body).digest()


def decode(data: bytes, source: str = "<bytes>") -> VoxelGrid:
    """Parse and verify a file's bytes. Raises VoxFileError naming what is wrong."""
    _verify(data, source)
    body = data[:-_DIGEST_BYTES]
    header_len = _PREFIX.unpack_from(data)[2]
    start = _PREFIX.size
    try:
        header = json.loads(body[start:start + header_len])
        shape = tuple(int(n) for n in header["shape"])
        offset = start + header_len
        decompressor = zstandard.ZstdDecompressor()
        planes = {}
        for entry in header["planes"]:
            blob = body[offset:offset + entry["stored_bytes"]]
            offset += entry["stored_bytes"]
            raw = decompressor.decompress(blob, max_output_size=entry["raw_bytes"])
            planes[entry["name"]] = unpack_bits(raw, shape)
    except (ValueError, KeyError, zstandard.ZstdError) as exc:  # checksum held, so the writer was wrong
        raise VoxFileError(f"{source}: inconsistent contents: {exc}") from None
    meta = {k: v for k, v in header.items() if k not in ("shape", "origin", "voxel_size", "planes")}
    spec = GridSpec(shape, tuple(float(o) for o in header["origin"]), float(header["voxel_size"]))
    return VoxelGrid(spec, planes["boundary"], planes["interior"], meta)


def _verify(data: bytes, source: str) -> None:
    if len(data) < _PREFIX.size + _DIGEST_BYTES:
        raise VoxFileError(f"{source}: truncated ({len(data)} bytes), not a complete .vox file")
    magic, version, header_len = _PREFIX.unpack_from(data)
    if magic != MAGIC:
        raise VoxFileError(f"{source}: not a .vox file (bad magic bytes)")
    if version != FORMAT_VERSION:
        raise VoxFileError(f"{source}: .vox format version {version}; this voxsph reads version {FORMAT_VERSION}")
    body, digest = data[:-_DIGEST_BYTES], data[-_DIGEST_BYTES:]
    if hashlib.sha256(body).digest() != digest:
        raise VoxFileError(f"{source}: checksum mismatch: the file is damaged or truncated")


def save(grid: VoxelGrid, path) -> int:
    """Write `grid` to `path` atomically (a reader sees the old file or the whole new one). Returns bytes written."""
    data = encode(grid)
    write_atomic(Path(path), data)
    return len(data)


def load(path) -> VoxelGrid:
    """Read a .vox file. Raises InputFileError (missing, unreadable) or VoxFileError (damaged)."""
    return decode(_read(path), str(path))


def _read(path) -> bytes:
    try:
        return Path(path).read_bytes()
    except FileNotFoundError:
        raise InputFileError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise InputFileError(f"{path}: is a directory, not a .vox file") from None
    except OSError as exc:
        raise InputFileError(f"{path}: cannot read ({exc.strerror})") from None


def read_header(path) -> dict:
    """The whole header, after verifying the file's checksum (planes are not unpacked)."""
    data = _read(path)
    _verify(data, str(path))
    header_len = _PREFIX.unpack_from(data)[2]
    return json.loads(data[_PREFIX.size:_PREFIX.size + header_len])


def _umask() -> int:
    umask = os.umask(0)  # the only way to read it is to set it: once, at import, before any thread writes files
    os.umask(umask)
    return umask


_UMASK = _umask()


def default_file_mode() -> int:
    """The mode a plain open() would give a new file (0o666 less the umask, as at import): mkstemp's 0o600 would
    hide results from the user's group and from other accounts reading a shared cache."""
    return 0o666 & ~_UMASK


def write_atomic(path: Path, data: bytes) -> None:
    """Write to a temporary file beside `path`, then rename: no partial file ever carries the final name."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            os.fchmod(handle.fileno(), default_file_mode())
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
