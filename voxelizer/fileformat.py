"""The .vox file: read and write, bit for bit as docs/vox-format.md describes.

    magic (8 bytes) | format version (u32 LE) | header length H (u32 LE) | header (H bytes, UTF-8 JSON)
    | boundary plane (zstd) | interior plane (zstd) | labels plane (zstd, version 2) | SHA-256 of every byte before it

The two bitplanes, before compression, are the paper's layout: nx·ny·ceil(nz/8) bytes, C order over (i, j, byte),
bits packed along z, least significant bit first (voxel k is bit k % 8 of byte k // 8). The labels plane is one
uint8 per voxel, nx·ny·nz bytes in C order over (i, j, k): which part of the request a solid voxel belongs to.
Version 1 files (no labels plane) still read, with labels None.
"""

from __future__ import annotations

import hashlib
import json
import struct
from pathlib import Path

import numpy as np
import zstandard

from foundation.errors import InputFileError, VoxFileError
from foundation.files import write_atomic

from .grid import FLOAT32_STEPS, GridSpec, VoxelGrid, grid_reach, pack_along_z

MAGIC = b"VOXSPH\x1a\n"
FORMAT_VERSION = 2
#: versions `decode` reads; it writes FORMAT_VERSION only
READ_VERSIONS = (1, 2)
PLANES = ("boundary", "interior", "labels")
#: how each plane's raw bytes hold its voxels; version 1 entries name no encoding and are all "bits"
ENCODINGS = {"boundary": "bits", "interior": "bits", "labels": "uint8"}
#: the labels plane is uint8, so a request can name at most this many parts
MAX_LABEL = 255
ZSTD_LEVEL = 3  # level 3 packs a 512³ plane in tens of ms; higher levels gain little on bitplanes
_PREFIX = struct.Struct("<8sII")
_DIGEST_BYTES = 32


def pack_bits(plane: np.ndarray) -> bytes:
    """bool (nx, ny, nz) -> nx·ny·ceil(nz/8) bytes, bits along z, LSB first."""
    return pack_along_z(plane).tobytes()


def unpack_bits(raw: bytes, shape: tuple[int, int, int]) -> np.ndarray:
    """Inverse of pack_bits."""
    nx, ny, nz = shape
    packed = np.frombuffer(raw, dtype=np.uint8).reshape(nx, ny, (nz + 7) // 8)
    return np.unpackbits(packed, axis=2, count=nz, bitorder="little").astype(bool)


def encode(grid: VoxelGrid) -> bytes:
    """The file's bytes for `grid`. A grid without labels (None) gets a zero plane and label_count 0.

    Raises ValueError when the labels break the format's rules (a label on a free voxel, above label_count).
    """
    packed = {"boundary": pack_bits(grid.boundary), "interior": pack_bits(grid.interior)}
    if grid.labels is not None:
        count = grid.meta.get("label_count", int(grid.labels.max(initial=0)))
        problem = labels_problem(grid.labels, grid.solid(), count)
        if problem:
            raise ValueError(problem)
        packed["labels"] = grid.labels.tobytes()  # C order over (i, j, k)
    return encode_packed(grid.spec, grid.meta, packed)


def encode_packed(spec: GridSpec, meta: dict, packed: dict[str, bytes]) -> bytes:
    """The file's bytes from planes already packed along z (as the device packs them).

    packed: "boundary" and "interior" as pack_bits gives them; "labels", nx·ny·nz uint8 bytes in C order, or
    absent: then a zero plane is written and label_count is 0 (no voxel attributed to any object).
    meta["label_count"]: the number of parts; without it, the largest label. Raises ValueError when a label
    exceeds it or the labels have the wrong length.
    """
    packed = dict(packed)
    header = dict(meta)
    header["label_count"] = _label_count(spec, meta, packed)
    compressor = zstandard.ZstdCompressor(level=ZSTD_LEVEL)
    blobs = [compressor.compress(packed[name]) for name in PLANES]
    header.update(
        shape=list(spec.shape),
        origin=list(spec.origin),
        voxel_size=spec.voxel_size,
        bit_order="z-packed, least significant bit first",
        codec="zstd",
        planes=[{"name": n, "encoding": ENCODINGS[n], "raw_bytes": len(packed[n]), "stored_bytes": len(b)}
                for n, b in zip(PLANES, blobs)],
    )
    header_bytes = json.dumps(header, sort_keys=True).encode()
    body = _PREFIX.pack(MAGIC, FORMAT_VERSION, len(header_bytes)) + header_bytes + b"".join(blobs)
    return body + hashlib.sha256(body).digest()


def _label_count(spec: GridSpec, meta: dict, packed: dict) -> int:
    """label_count for the header; fills in a zero labels plane where `packed` has none."""
    if packed.get("labels") is None:
        packed["labels"] = bytes(spec.count)
        return 0
    if len(packed["labels"]) != spec.count:
        raise ValueError(f"the labels plane has {len(packed['labels'])} bytes; the grid has {spec.count} voxels")
    top = int(np.frombuffer(packed["labels"], dtype=np.uint8).max(initial=0))
    count = int(meta.get("label_count", top))
    if not top <= count <= MAX_LABEL:
        raise ValueError(f"label {top} with label_count {count}: labels run from 1 to label_count <= {MAX_LABEL}")
    return count


def labels_problem(labels: np.ndarray, solid: np.ndarray, label_count: int) -> str | None:
    """What breaks the labels plane's rules (labels in 0..label_count, 0 on every free voxel), or None."""
    top = int(labels.max(initial=0))
    if top > label_count:
        return f"label {top} exceeds label_count {label_count}"
    stray = int(np.count_nonzero(labels[~solid]))
    if stray:
        return f"{stray} free voxels carry a label"
    return None


def decode(data: bytes, source: str = "<bytes>") -> VoxelGrid:
    """Parse and verify a file's bytes (format version 1 or 2). Raises VoxFileError naming what is wrong.

    A version-1 file gives labels None.
    """
    version = _verify(data, source)
    body = data[:-_DIGEST_BYTES]
    header = checked_header(data, source, version)
    header_len = _PREFIX.unpack_from(data)[2]
    start = _PREFIX.size
    try:
        shape = tuple(int(n) for n in header["shape"])
        offset = start + header_len
        decompressor = zstandard.ZstdDecompressor()
        planes, packed = {}, {}
        for entry in header["planes"]:
            blob = body[offset:offset + entry["stored_bytes"]]
            offset += entry["stored_bytes"]
            raw = decompressor.decompress(blob, max_output_size=entry["raw_bytes"])
            planes[entry["name"]] = unpack_plane(raw, shape, entry.get("encoding", "bits"))
            if entry.get("encoding", "bits") == "bits":
                packed[entry["name"]] = raw
        labels, problem = None, None
        if version >= 2:  # version 1 has no labels plane
            labels = planes["labels"]
            problem = labels_problem(labels, planes["boundary"] | planes["interior"], int(header["label_count"]))
    except (ValueError, KeyError, TypeError, zstandard.ZstdError) as exc:  # checksum held, so the writer was wrong
        raise VoxFileError(f"{source}: inconsistent contents: {exc}") from None
    if problem:
        raise VoxFileError(f"{source}: inconsistent labels plane: {problem}")
    meta = {k: v for k, v in header.items() if k not in ("shape", "origin", "voxel_size", "planes")}
    spec = GridSpec(shape, tuple(float(o) for o in header["origin"]), float(header["voxel_size"]))
    return VoxelGrid(spec, planes["boundary"], planes["interior"], meta, labels,
                     packed if {"boundary", "interior"} <= set(packed) else None)


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and bool(np.isfinite(v))


def checked_header(data: bytes, source: str, version: int) -> dict:
    """The header of a file whose checksum held, every field the reader uses checked against the payload first:
    a well-formed file can still describe an impossible grid (a writer's bug, or a hand edit under a fresh
    checksum). Raises VoxFileError naming the field and what is allowed."""
    def bad(what: str):
        return VoxFileError(f"{source}: header: {what}")

    header_len = _PREFIX.unpack_from(data)[2]
    payload = len(data) - _DIGEST_BYTES - _PREFIX.size
    if not 0 < header_len <= payload:
        raise bad(f"length {header_len} does not fit the file ({payload} bytes after the prefix)")
    try:
        header = json.loads(data[_PREFIX.size:_PREFIX.size + header_len].decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise bad(f"not UTF-8 JSON ({exc.__class__.__name__})") from None
    if not isinstance(header, dict):
        raise bad(f"a {type(header).__name__}, expected a JSON object")
    shape = header.get("shape")
    if not (isinstance(shape, list) and len(shape) == 3 and all(_is_int(n) and n > 0 for n in shape)):
        raise bad(f"shape {shape!r}: expected three positive integers")
    origin = header.get("origin")
    if not (isinstance(origin, list) and len(origin) == 3 and all(_is_finite(o) for o in origin)):
        raise bad(f"origin {origin!r}: expected three finite numbers")
    size = header.get("voxel_size")
    if not (_is_finite(size) and size > 0):
        raise bad(f"voxel_size {size!r}: expected a finite number > 0")
    reach = grid_reach(origin, shape, size)
    if reach / size > FLOAT32_STEPS:  # written before fit_grid refused such grids: no kernel can locate its voxels
        raise bad(f"voxel_size {size!r} at coordinates up to {reach:.3g}: finer than float32 positions resolve")
    planes = header.get("planes")
    wanted = PLANES if version >= 2 else PLANES[:2]
    if not (isinstance(planes, list) and all(isinstance(e, dict) for e in planes)
            and sorted(e.get("name") for e in planes if isinstance(e.get("name"), str)) == sorted(wanted)
            and len(planes) == len(wanted)):
        raise bad(f"planes: expected one entry each for {', '.join(wanted)}")
    nx, ny, nz = shape
    stored = 0
    for entry in planes:
        name, encoding = entry["name"], entry.get("encoding", "bits")
        if encoding != ENCODINGS[name]:
            raise bad(f"plane {name}: encoding {encoding!r}, expected {ENCODINGS[name]!r}")
        raw = nx * ny * ((nz + 7) // 8) if encoding == "bits" else nx * ny * nz
        if entry.get("raw_bytes") != raw:
            raise bad(f"plane {name}: raw_bytes {entry.get('raw_bytes')!r}, the shape {shape} needs {raw}")
        if not (_is_int(entry.get("stored_bytes")) and entry["stored_bytes"] >= 0):
            raise bad(f"plane {name}: stored_bytes {entry.get('stored_bytes')!r}, expected an integer ≥ 0")
        stored += entry["stored_bytes"]
    if stored != payload - header_len:
        raise bad(f"the planes' stored_bytes add up to {stored}, the file holds {payload - header_len} after the "
                  "header")
    if version >= 2 and not (_is_int(header.get("label_count")) and 0 <= header["label_count"] <= MAX_LABEL):
        raise bad(f"label_count {header.get('label_count')!r}: expected an integer 0-{MAX_LABEL}")
    return header


def unpack_plane(raw: bytes, shape: tuple[int, int, int], encoding: str) -> np.ndarray:
    """A plane's raw bytes as an array of `shape`: bool for "bits", uint8 for "uint8". Raises ValueError."""
    if encoding == "bits":
        return unpack_bits(raw, shape)
    if encoding == "uint8":
        return np.frombuffer(raw, dtype=np.uint8).reshape(shape).copy()  # a writable array, like the bitplanes
    raise ValueError(f"unknown plane encoding {encoding!r}")


def _verify(data: bytes, source: str) -> int:
    """Check length, magic, version and checksum; return the format version."""
    if len(data) < _PREFIX.size + _DIGEST_BYTES:
        raise VoxFileError(f"{source}: truncated ({len(data)} bytes), not a complete .vox file")
    magic, version, header_len = _PREFIX.unpack_from(data)
    if magic != MAGIC:
        raise VoxFileError(f"{source}: not a .vox file (bad magic bytes)")
    if version not in READ_VERSIONS:
        known = " and ".join(str(v) for v in READ_VERSIONS)
        raise VoxFileError(f"{source}: .vox format version {version}; this voxsph reads versions {known}")
    body, digest = data[:-_DIGEST_BYTES], data[-_DIGEST_BYTES:]
    if hashlib.sha256(body).digest() != digest:
        raise VoxFileError(f"{source}: checksum mismatch: the file is damaged or truncated")
    return version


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
    """The whole header, after verifying the file's checksum (planes are not unpacked), plus "format_version"
    (from the prefix, not stored in the header)."""
    data = _read(path)
    version = _verify(data, str(path))
    return dict(checked_header(data, str(path), version), format_version=version)
