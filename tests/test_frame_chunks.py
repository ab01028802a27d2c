"""A frame's chunks deflated in a thread pool and stored directly (simulator/output/chunks.py) read back as
HDF5's own filters would have written them."""

import h5py
import numpy as np
import pytest

from simulator.output import chunks
from simulator.output.writer import OBSERVABLES, TrajectoryWriter


@pytest.fixture
def small_chunks(monkeypatch):
    """Chunks of 1,000 particles, so that a test frame spans several and ends in a partial one."""
    monkeypatch.setattr(chunks, "PARTICLES_PER_CHUNK", 1000)


def frame(n, seed):
    rng = np.random.default_rng(seed)
    x = rng.random((n, 3)).astype(np.float32)
    v = rng.normal(size=(n, 3)).astype(np.float32)
    rho = (1000.0 + rng.normal(size=n)).astype(np.float32)
    return x, v, rho, np.maximum(rho - 1000.0, 0.0) * 2000.0


def test_frames_stored_chunk_by_chunk_read_back_exactly(tmp_path, small_chunks):
    n = 2_500  # three chunks, the last half full
    writer = TrajectoryWriter(tmp_path / "run.h5", n, {"tool_version": "test"})
    frames = [frame(n, seed) for seed in range(3)]
    order = np.random.default_rng(9).permutation(n).astype(np.int32)
    for k, (x, v, rho, p) in enumerate(frames):
        writer.append(0.1 * k, k, x, v, rho, p, {name: 0.0 for name in OBSERVABLES}, solver_order=order)
    with h5py.File(tmp_path / "run.h5") as f:
        position = f["particles/fluid/position/value"]
        assert position.chunks == (1, 1000, 3) and position.shuffle and position.compression == "gzip"
        for k, (x, v, rho, p) in enumerate(frames):
            assert np.array_equal(position[k], x), f"frame {k}: positions differ"
            assert np.array_equal(f["particles/fluid/velocity/value"][k], v)
            assert np.array_equal(f["particles/fluid/density/value"][k], rho)
            assert np.array_equal(f["particles/fluid/pressure/value"][k], p)
            assert np.array_equal(f["particles/fluid/solver_order/value"][k], order)
        # a partial read decodes only the chunks it meets, each on its own
        assert np.array_equal(position[1, 1990:2010], frames[1][0][1990:2010])


def test_stored_bytes_are_hdf5s_own(tmp_path, small_chunks):
    """The same frame through HDF5's filters and through the pool: the same chunk bytes on disk."""
    x = frame(1_000, 4)[0]
    with h5py.File(tmp_path / "both.h5", "w") as f:
        for name in ("hdf5", "pool"):
            f.create_dataset(name, shape=(1, 1_000, 3), dtype=np.float32, chunks=(1, 1_000, 3),
                             compression="gzip", compression_opts=1, shuffle=True)
        f["hdf5"][0] = x
        chunks.write_frame(f["pool"], 0, x)
        stored = [f[name].id.read_direct_chunk((0, 0, 0))[1] for name in ("hdf5", "pool")]
    assert stored[0] == stored[1]


def test_other_layouts_are_written_the_usual_way(tmp_path):
    """A frame a whole chunk (files written before chunks.py, resumed) or a dataset without deflate."""
    x = frame(1_500, 5)[0]
    with h5py.File(tmp_path / "old.h5", "w") as f:
        whole = f.create_dataset("whole", shape=(2, 1_500, 3), dtype=np.float32, chunks=(1, 1_500, 3),
                                 compression="gzip", compression_opts=1, shuffle=True)
        plain = f.create_dataset("plain", shape=(2, 1_500, 3), dtype=np.float32, chunks=(1, 500, 3))
        chunks.write_frame(whole, 1, x)
        chunks.write_frame(plain, 1, x)
        assert np.array_equal(whole[1], x) and np.array_equal(plain[1], x)


def test_a_forked_child_deflates_with_threads_of_its_own(tmp_path, small_chunks):
    """A batch's worker forked after the parent wrote frames: the parent's pool threads are not in the child."""
    import multiprocessing

    x = frame(2_500, 6)[0]
    with h5py.File(tmp_path / "parent.h5", "w") as f:  # the parent's pool starts here
        f.create_dataset("x", shape=(1, 2_500, 3), dtype=np.float32, chunks=(1, 1_000, 3), compression="gzip",
                         compression_opts=1, shuffle=True)
        chunks.write_frame(f["x"], 0, x)
    child = multiprocessing.get_context("fork").Process(target=_write_in_child, args=(tmp_path / "child.h5", x))
    child.start()
    child.join(timeout=60)
    assert child.exitcode == 0, f"the forked child's write hung or failed (exit code {child.exitcode})"
    with h5py.File(tmp_path / "child.h5") as f:
        assert np.array_equal(f["x"][0], x)


def _write_in_child(path, x):
    with h5py.File(path, "w") as f:
        f.create_dataset("x", shape=(1, len(x), 3), dtype=np.float32, chunks=(1, 1_000, 3), compression="gzip",
                         compression_opts=1, shuffle=True)
        chunks.write_frame(f["x"], 0, x)
