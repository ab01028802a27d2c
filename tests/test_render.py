"""`simulate render` and `simulate export` on CPU without a display: pictures of the asked size that show the
particles and the boundary, movies with the asked frames, point files that read back equal to the run, and a
clear one-line error for each bad input, with nothing written."""

import json
import warnings

import h5py
import imageio.v2 as imageio
import numpy as np
import pytest
import trimesh
from click.testing import CliRunner

from cli.simulate import main
from simulator.output.render import FrameRenderer, colour_values
from simulator.pipeline.run import run_scene
from simulator.output.runfile import find_voxel_file, open_run

SCENE = """
[scene]
name = "obstacle"
particle_spacing = 0.03
voxel_size = 0.02
domain = { min = [0.0, 0.0, 0.0], max = [0.6, 0.4, 0.2] }
[[object]]
mesh = "box.obj"
translate = [0.4, 0.06, 0.1]
[[fluid]]
min = [0.0, 0.0, 0.0]
max = [0.18, 0.3, 0.2]
[time]
end = 0.2
output_rate = 20.0
"""
FRAMES = 5  # frame 0 and 0.2 s at 20 frames/s


def cli(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    """A 420-particle dam break against a box, 5 frames, on CPU (a second or two)."""
    out = tmp_path_factory.mktemp("render")
    trimesh.creation.box((0.1, 0.12, 0.12)).export(out / "box.obj")
    (out / "obstacle.toml").write_text(SCENE)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a coarse, fast dam break is compressed beyond 3%: not what is tested
        summary = run_scene(out / "obstacle.toml", output=out / "run.h5", device="cpu", cache_directory=out / "cache")
    assert summary["frames_written"] == FRAMES
    return out / "run.h5"


def stored(path, index):
    with h5py.File(path, "r") as f:
        return {name: f[f"particles/fluid/{name}/value"][index] for name in ("position", "velocity", "density")}


def renderer(run, size=(400, 300), view="z"):
    grid, _, note = find_voxel_file(run)
    lower = np.asarray(grid.origin)
    return FrameRenderer(run, quantity="speed", view=view, size=size, scale=(0.0, 3.0), grid=grid, note=note,
                         box=(lower, lower + np.asarray(grid.shape) * grid.voxel_size))


def test_png_has_the_asked_size_and_differs_from_an_empty_frame_where_the_particles_are(run_file):
    run = open_run(run_file)
    draw = renderer(run)
    frame = run.frame(0)
    full = draw.draw(frame)
    empty = draw.draw(dict(frame, position=frame["position"][:0], velocity=frame["velocity"][:0],
                           density=frame["density"][:0]))
    assert full.shape == (300, 400, 3) and full.std() > 10
    changed = np.any(full != empty, axis=-1)
    box = draw.ax.get_window_extent()  # the title (its particle count) differs too: look inside the axes only
    inside = np.zeros_like(changed)
    inside[300 - int(box.y1):300 - int(box.y0), int(box.x0):int(box.x1)] = True
    rows, cols = np.nonzero(changed & inside)
    assert len(rows) > 2000, "the particles cover part of the picture"
    # every changed pixel lies within the fluid block's projection (x 0-0.18 m, y 0-0.3 m) plus a particle radius
    (left, bottom), (right, top) = draw.ax.transData.transform([(-0.03, -0.03), (0.21, 0.33)])
    assert cols.min() >= left and cols.max() <= right
    assert 300 - rows.max() >= bottom and 300 - rows.min() <= top  # pixel rows count from the top


def test_cli_png_views_colours_and_sizes(run_file, tmp_path):
    images = {}
    for view, colour, size in (("z", "speed", "640x480"), ("iso", "density", "500x400"), ("x", "speed", "300x200")):
        out = tmp_path / f"{view}.png"
        result = cli("render", run_file, "-o", out, "--view", view, "--color", colour, "--size", size, "--json")
        assert result.exit_code == 0, result.output
        summary = json.loads(result.stdout)
        assert summary["frames"] == [FRAMES - 1] and summary["boundary"], "the last frame, over the voxel file"
        width, height = map(int, size.split("x"))
        images[view] = imageio.imread(out)
        assert images[view].shape[:2] == (height, width) and images[view][..., :3].std() > 10
    low, high = json.loads(cli("render", run_file, "-o", tmp_path / "d.png", "--color", "density",
                               "--json").stdout)["color_range"]
    last = stored(run_file, -1)
    assert low == -high and high == pytest.approx(np.abs(last["density"] / 1000.0 - 1).max() * 100, rel=1e-5)
    low, high = json.loads(cli("render", run_file, "-o", tmp_path / "p.png", "--color", "pressure",
                               "--json").stdout)["color_range"]
    with h5py.File(run_file, "r") as f:
        pressure = f["particles/fluid/pressure/value"][-1]
    assert low == 0.0 and high == pytest.approx(pressure.max(), rel=1e-5), "the stored field, from 0"
    first, last_png = tmp_path / "first.png", tmp_path / "last.png"
    assert cli("render", run_file, "-o", first, "--frame", 0).exit_code == 0
    assert cli("render", run_file, "-o", last_png, "--frame", -1).exit_code == 0
    assert np.count_nonzero(np.any(imageio.imread(first) != imageio.imread(last_png), axis=-1)) > 1000


def test_boundary_from_the_voxel_file_else_the_domain_box_and_a_note(run_file, tmp_path):
    with_grid = tmp_path / "grid.png"
    result = cli("render", run_file, "-o", with_grid, "--frame", 0, "--json")
    assert json.loads(result.stdout)["boundary"]
    copy = tmp_path / "moved.h5"
    copy.write_bytes(run_file.read_bytes())
    with h5py.File(copy, "a") as f:  # as if the cache were cleared: the file it names and its key are gone
        f["parameters"].attrs["vox_path"] = str(tmp_path / "gone.vox")
    without = tmp_path / "box.png"
    result = cli("render", copy, "-o", without, "--frame", 0, "--cache-dir", tmp_path / "empty-cache", "--json")
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert not summary["boundary"] and "voxel file not found" in summary["note"]
    # the obstacle (x 0.35-0.45 m, y 0-0.12 m) is grey in the first picture only
    run = open_run(run_file)
    (col, row) = renderer(run, size=(1000, 700)).ax.transData.transform((0.43, 0.03))
    a, b = imageio.imread(with_grid), imageio.imread(without)
    patch = (slice(700 - int(row) - 3, 700 - int(row) + 3), slice(int(col) - 3, int(col) + 3))
    assert a[patch].mean() < 235 and b[patch].mean() > 250, (a[patch].mean(), b[patch].mean())


def pixel_at(image, run_file, point, size=(1000, 700)):
    """The RGB at world point (x, y) of a z view of the run's picture of `size`."""
    (col, row) = renderer(open_run(run_file), size=size).ax.transData.transform(point)
    return image[size[1] - int(row), int(col), :3].astype(int)


def test_surface_picture_shades_the_fluid_by_speed_and_draws_the_obstacle_mesh(run_file, tmp_path):
    out = tmp_path / "surface.png"
    result = cli("render", run_file, "-o", out, "--surface", "--frame", 0, "--json")
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["surface"] and "objects: the scene's meshes" in summary["note"]
    image = imageio.imread(out)
    obstacle = pixel_at(image, run_file, (0.40, 0.06))  # the box, x 0.35-0.45 m, y 0-0.12 m
    fluid = pixel_at(image, run_file, (0.09, 0.15))  # frame 0's block, x 0-0.18 m, y 0-0.3 m
    empty = pixel_at(image, run_file, (0.27, 0.36))
    assert obstacle.max() - obstacle.min() < 15 and obstacle.mean() < 230, f"obstacle {obstacle}: shaded grey"
    assert fluid.max() - fluid.min() > 40, f"fluid {fluid}: a colour of the speed's map, not grey"
    assert empty.min() > 245, f"between them {empty}: white"
    # a run that stores neither its meshes nor its scene: the voxel boundary stands in for the objects
    bare = tmp_path / "bare.h5"
    bare.write_bytes(run_file.read_bytes())
    with h5py.File(bare, "a") as f:
        del f["obstacles"]
        del f["parameters"].attrs["scene_text"]
    result = cli("render", bare, "-o", tmp_path / "bare.png", "--surface", "--frame", 0, "--json")
    assert result.exit_code == 0, result.output
    assert "objects: the voxel boundary" in json.loads(result.stdout)["note"]
    voxels = pixel_at(imageio.imread(tmp_path / "bare.png"), run_file, (0.40, 0.06))
    assert voxels.max() - voxels.min() < 15 and voxels.mean() < 230, f"voxel boundary {voxels}: shaded grey"


def test_gif_has_the_asked_frames_and_one_colour_scale(run_file, tmp_path):
    out = tmp_path / "movie.gif"
    result = cli("render", run_file, "-o", out, "--frames", "0:5:2", "--size", "320x240", "--fps", 5, "--json")
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["frames"] == [0, 2, 4]
    frames = imageio.mimread(out)
    assert len(frames) == 3 and all(f.shape[:2] == (240, 320) for f in frames)
    fastest = max(np.linalg.norm(stored(run_file, i)["velocity"], axis=1).max() for i in (0, 2, 4))
    assert summary["color_range"] == [0.0, pytest.approx(fastest, rel=1e-5)]

def test_default_output_is_a_picture_here(run_file, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert cli("render", run_file, "--size", "200x150").exit_code == 0
    assert cli("render", run_file, "--frames", "-2:", "--size", "200x150").exit_code == 0
    assert len(imageio.imread("run.png").shape) == 3 and len(imageio.mimread("run.gif")) == 2


def test_mp4_when_imageio_ffmpeg_is_there_else_a_clear_error(run_file, tmp_path, monkeypatch):
    from foundation import picture

    out = tmp_path / "movie.mp4"
    if picture.mp4_available():
        result = cli("render", run_file, "-o", out, "--size", "320x240")
        assert result.exit_code == 0, result.output
        reader = imageio.get_reader(out, format="FFMPEG")
        assert reader.count_frames() == FRAMES and reader.get_data(0).shape[:2] == (240, 320)
        out.unlink()
    monkeypatch.setattr(picture, "mp4_available", lambda: False)
    result = cli("render", run_file, "-o", out)
    assert result.exit_code == 2 and "imageio-ffmpeg" in result.output and ".gif works" in result.output
    assert not out.exists()


@pytest.mark.parametrize("fmt", ["ply", "vtk"])
def test_export_reads_back_equal_to_the_run(run_file, tmp_path, fmt):
    import meshio

    result = cli("export", run_file, "--format", fmt, "-o", tmp_path / "out", "--json")
    assert result.exit_code == 0, result.output
    files = json.loads(result.stdout)["files"]
    assert [p.split("/")[-1] for p in files] == [f"run_{i:04d}.{fmt}" for i in range(FRAMES)]
    for index, path in enumerate(files):
        mesh, want = meshio.read(path), stored(run_file, index)
        data = {k: np.asarray(v).reshape(len(mesh.points), -1).squeeze() for k, v in mesh.point_data.items()}
        velocity = np.column_stack([data["vx"], data["vy"], data["vz"]]) if fmt == "ply" else data["velocity"]
        assert np.array_equal(mesh.points, want["position"]), "float32 positions, bit for bit"
        assert np.array_equal(velocity, want["velocity"]) and np.array_equal(data["density"], want["density"])
        assert np.allclose(data["speed"], np.linalg.norm(want["velocity"], axis=1), rtol=1e-6)


def test_export_patterns_and_a_single_file(run_file, tmp_path):
    result = cli("export", run_file, "--frames", "1:4:2", "-o", tmp_path / "fluid_{frame:03d}.ply")
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in tmp_path.glob("*.ply")) == ["fluid_001.ply", "fluid_003.ply"]
    cloud = trimesh.load(tmp_path / "fluid_003.ply")  # what splashsurf reads: vertices x, y, z
    assert np.array_equal(np.asarray(cloud.vertices, np.float32), stored(run_file, 3)["position"])
    assert cli("export", run_file, "--frame", -1, "-o", tmp_path / "last.vtk").exit_code == 0
    assert (tmp_path / "last.vtk").is_file()


def test_colour_values(run_file):
    frame = open_run(run_file).frame(2)
    assert np.allclose(colour_values(frame, "speed", 1000.0), np.linalg.norm(frame["velocity"], axis=1))
    assert np.allclose(colour_values(frame, "density", 1000.0), (frame["density"] - 1000.0) / 10.0, atol=1e-3)


@pytest.mark.parametrize("command, source, args, code, message", [
    ("render", "missing", [], 3, "no such file"),
    ("render", "text", [], 3, "not an HDF5 file"),
    ("render", "other hdf5", [], 3, "not a voxsph run"),
    ("render", "run", ["--frame", "5"], 2, "--frame 5 is out of range: the run has 5 frames (0-4"),
    ("render", "run", ["--frames", "0:9"], 2, "out of range"),
    ("render", "run", ["--frames", "a:b"], 2, "expected A:B or A:B:STEP"),
    ("render", "run", ["--size", "12x9000"], 2, "64-8192 pixels"),
    ("render", "run", ["--size", "big"], 2, "expected WIDTHxHEIGHT"),
    ("render", "run", ["--color", "red"], 2, "'red' is not one of 'speed', 'density', 'pressure'"),
    ("render", "run", ["--frames", "0:3", "-o", "{tmp}/out.png"], 2, "a PNG holds one frame"),
    ("render", "run", ["-o", "{tmp}/out.jpg"], 2, "allowed: .png, .gif, .mp4"),
    ("export", "run", ["--format", "vtk", "-o", "{tmp}/f_{frame}.ply"], 2, "the format is vtk"),
    ("export", "run", ["-o", "{tmp}/one.ply"], 2, "need a folder or a pattern"),
    ("export", "run", ["--frame", "0", "--format", "vtk", "-o", "{tmp}/one.ply"], 2, "ends in .ply but the format is vtk"),
    ("render", "run", ["--size", "641x480", "-o", "{tmp}/m.mp4"], 2, "needs an even width and height"),
    ("export", "missing", ["-o", "{tmp}/out"], 3, "no such file"),
])
def test_bad_input_is_one_clear_line_and_writes_nothing(run_file, tmp_path, command, source, args, code, message):
    path = {"missing": tmp_path / "absent.h5", "text": tmp_path / "notes.h5", "other hdf5": tmp_path / "other.h5",
            "run": run_file}[source]
    if source == "text":
        path.write_text("not a run\n")
    elif source == "other hdf5":
        with h5py.File(path, "w") as f:
            f["data"] = np.arange(3)
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    if "-o" not in args:
        args += ["-o", tmp_path / ("out.png" if command == "render" else "out")]
    before = set(tmp_path.iterdir())
    result = cli(command, path, *args)
    assert result.exit_code == code, result.output
    assert message in result.output and "Traceback" not in result.output
    assert set(tmp_path.iterdir()) == before, "no file, partial or whole, is left"


def test_ply_header_stays_ascii_and_one_line_per_item():
    from simulator.output.export import ply_bytes

    frame = {"position": np.zeros((2, 3), np.float32), "velocity": np.zeros((2, 3), np.float32),
             "density": np.full(2, 1000.0, np.float32)}
    data = ply_bytes(frame, comment="Tänk\nzwei")
    header = data[:data.index(b"end_header")].decode("ascii").splitlines()
    assert header[2] == "comment T?nk zwei" and header[3] == "element vertex 2"


def damage(path, how):
    """A copy of the run at `path` damaged as a bad-input corpus does it (issue 16's run-file family)."""
    with h5py.File(path, "a") as f:
        fluid = f["particles/fluid"]
        if how == "no velocity":
            del fluid["velocity"]
        elif how == "1-D positions":
            del fluid["position/value"]
            fluid["position/value"] = np.zeros(10, np.float32)
        elif how == "empty position group":
            for key in ("value", "time", "step"):
                del fluid[f"position/{key}"]
        elif how == "time longer than values":
            time = fluid["density/time"]
            time.resize(time.shape[0] + 7, axis=0)
        elif how == "2-D densities":
            del fluid["density/value"]
            fluid["density/value"] = np.zeros((FRAMES, 3, 3), np.float32)
        elif how == "corrupt chunk":
            info = fluid["velocity/value"].id.get_chunk_info(2)
            offset, size = info.byte_offset, info.size
    if how == "corrupt chunk":  # the third frame's compressed velocities overwritten with noise
        with open(path, "r+b") as raw:
            raw.seek(offset)
            raw.write(np.random.default_rng(0).integers(0, 256, size, dtype=np.uint8).tobytes())


@pytest.mark.parametrize("how, code, message", [
    ("no velocity", 7, "/particles/fluid/velocity/value is missing"),
    ("1-D positions", 7, "/particles/fluid/position/value has shape (10,)"),
    ("empty position group", 7, "/particles/fluid/position/value is missing"),
    ("2-D densities", 7, "/particles/fluid/density/value has shape (5, 3, 3), expected (frames, 420)"),
    ("corrupt chunk", 7, "frame 2 cannot be read"),
])
@pytest.mark.parametrize("command", ["render", "export"])
def test_a_damaged_run_file_is_named_and_leaves_no_output(run_file, tmp_path, how, code, message, command):
    """Issue 16: damaged run files gave IndexError / KeyError / OSError tracebacks, and an export that failed
    part-way left the frames before the failure on disk."""
    import shutil

    path = tmp_path / "damaged.h5"
    shutil.copy(run_file, path)
    damage(path, how)
    out = tmp_path / "out"
    args = ["--frames", "0:5", "-o", out / "movie.gif"] if command == "render" else ["-o", out]
    out.mkdir()
    result = cli(command, path, *args)
    assert result.exit_code == code and message in result.output and "Traceback" not in result.output, \
        f"{how}: exit {result.exit_code}: {result.output[-500:]}"
    assert list(out.iterdir()) == [], f"{how}: {command} left {sorted(p.name for p in out.iterdir())}"


def test_a_torn_last_frame_is_left_out_not_a_crash(run_file, tmp_path):
    """A run killed between two of a frame's datasets holds one series a frame longer than the others: readers
    take the frames every series holds (the time axis longer than the values gave an IndexError)."""
    import shutil

    path = tmp_path / "torn.h5"
    shutil.copy(run_file, path)
    damage(path, "time longer than values")
    assert open_run(path).frames == FRAMES
    result = cli("export", path, "-o", tmp_path / "out")
    assert result.exit_code == 0 and len(list((tmp_path / "out").iterdir())) == FRAMES, result.output
