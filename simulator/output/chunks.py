"""A frame's particle data compressed on every core, then stored as HDF5 would have stored it.

HDF5 runs a dataset's filters on the writing thread, one chunk after another: a frame of 13.8M particles (36 B
each) took ~30 s at gzip level 1 on one core, while the GPU waited for the next frame's steps. Here each chunk of
the frame is shuffled and deflated in a thread pool (zlib lets go of the GIL while it deflates) and written as the
chunk's stored bytes (`write_direct_chunk`): the dataset's own filters (shuffle, then deflate at its level) in
HDF5's byte layout, so every reader decodes it as if HDF5 had compressed it. A dataset whose filters are others
(or none) is written the usual way.
"""

from __future__ import annotations

import os
import zlib
from concurrent.futures import ThreadPoolExecutor

import numpy as np

#: particles per chunk of a frame's dataset (positions: 768 kB a chunk before compression): enough chunks for every
#: core in a large frame, each large enough that its deflate, not the pool's hand-off, takes the time
PARTICLES_PER_CHUNK = 1 << 16

_pool: ThreadPoolExecutor | None = None
_pool_pid = None  # the process that made it: a forked child has none of its threads


def frame_chunks(n: int, tail: tuple) -> tuple:
    """The chunk shape of a (frames, n, *tail) dataset: one frame, PARTICLES_PER_CHUNK particles (all, if fewer)."""
    return (1, max(1, min(n, PARTICLES_PER_CHUNK)), *tail)


def _stored_bytes(block: np.ndarray, shuffle: bool, level: int) -> bytes:
    raw = np.ascontiguousarray(block)
    if shuffle:  # HDF5's shuffle: the first byte of every element, then the second, ... (tobytes: one copy)
        raw = raw.view(np.uint8).reshape(-1, raw.dtype.itemsize).T
    return zlib.compress(raw.tobytes(), level)


def _direct(dataset) -> bool:
    """Whether `dataset` takes pre-compressed chunks here: deflate (with or without shuffle) and nothing else,
    chunked one frame deep across whole rows."""
    chunks = dataset.chunks
    return (dataset.compression == "gzip" and not dataset.fletcher32 and dataset.scaleoffset is None
            and chunks is not None and chunks[0] == 1 and tuple(chunks[2:]) == tuple(dataset.shape[2:])
            and dataset.ndim >= 2)


def write_frame(dataset, frame: int, values) -> None:
    """dataset[frame] = values (shape dataset.shape[1:]), its chunks deflated on every core."""
    global _pool, _pool_pid
    values = np.asarray(values, dtype=dataset.dtype)
    if not _direct(dataset):
        dataset[frame] = values
        return
    rows = dataset.chunks[1]
    n = dataset.shape[1]
    starts = range(0, n, rows)

    def block(start):
        part = values[start:start + rows]
        if len(part) < rows:  # an edge chunk is stored whole, padded
            part = np.concatenate([part, np.zeros((rows - len(part), *part.shape[1:]), part.dtype)])
        return _stored_bytes(part, dataset.shuffle, dataset.compression_opts)

    if _pool is None or _pool_pid != os.getpid():
        _pool = ThreadPoolExecutor(max_workers=os.cpu_count() or 1, thread_name_prefix="deflate")
        _pool_pid = os.getpid()
    tail = (0,) * (dataset.ndim - 2)
    for start, stored in zip(starts, _pool.map(block, starts)):  # in order, while later chunks deflate
        dataset.id.write_direct_chunk((frame, start, *tail), stored)
