"""Issue 19's emitters before the solver: the nozzle's lattice, the layers' times (a continuous column whatever
the time step), the volume rate asked, the capacity, and clear errors for sections that cannot be."""

import re

import numpy as np
import pytest

from simulator.sph.emitters import capacity, nozzle_points, resolve
from foundation.errors import SceneError
from simulator.config.flows import Emitter
from simulator.config import scene_from_dict

SPACING = 0.01


def emitter(**keys) -> Emitter:
    base = dict(name="tap", centre=(0.2, 0.5, 0.1), normal=(0.0, -1.0, 0.0), radius=0.05, size=None, speed=1.0,
                rate=None, start=0.0, stop=None)
    return Emitter(**{**base, **keys})


@pytest.mark.parametrize("normal", [(0.0, -1.0, 0.0), (1.0, 0.0, 0.0), (0.6, -0.8, 0.0)])
def test_a_disc_is_a_lattice_in_the_nozzle_plane_filling_the_disc(normal):
    e = emitter(normal=normal)
    points = nozzle_points(e, SPACING)
    offsets = points - np.asarray(e.centre)
    assert np.allclose(offsets @ np.asarray(normal), 0, atol=1e-12), "off the nozzle's plane"
    assert np.linalg.norm(offsets, axis=1).max() <= 0.05 + 1e-12
    assert np.allclose(offsets.mean(axis=0), 0, atol=1e-12), "not centred"
    assert abs(len(points) * SPACING**2 / (np.pi * 0.05**2) - 1) < 0.05, len(points)
    gaps = np.linalg.norm(offsets[:, None] - offsets[None], axis=-1) + np.eye(len(points))
    assert gaps.min() == pytest.approx(SPACING), "the lattice's pitch is the spacing"


def test_a_rectangle_holds_whole_spacings_along_its_two_sides():
    e = emitter(radius=None, size=(0.04, 0.02), normal=(0.0, 0.0, 1.0))
    points = nozzle_points(e, SPACING)
    assert len(points) == 4 * 2
    a, b = e.axes()
    offsets = points - np.asarray(e.centre)
    assert np.allclose(a, [1, 0, 0]) and np.allclose(b, [0, 1, 0])
    assert np.ptp(offsets @ a) == pytest.approx(0.03) and np.ptp(offsets @ b) == pytest.approx(0.01)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_layers_enter_one_spacing_apart_whatever_the_time_step(seed):
    """Steps of random length (0.1-0.9 of a layer's interval); every layer due enters, placed where it would be
    had it entered on time: along the flow, neighbouring layers lie exactly one spacing apart."""
    nozzle = resolve(emitter(speed=0.7, start=0.013, stop=0.2), SPACING, end=1.0)
    rng = np.random.default_rng(seed)
    t, layers = 0.0, []
    while t < 0.25:
        dt = rng.uniform(0.1, 0.9) * nozzle.interval
        t += dt
        layers = [x + nozzle.velocity * dt for x in layers]  # free flight through the step
        layers += [nozzle.layer(k, t) for k in range(len(layers), nozzle.layers_due(t))]
    depth = sorted(float(np.mean(x @ nozzle.velocity) / nozzle.speed) for x in layers)
    assert len(layers) == int(np.ceil((0.2 - 0.013) / nozzle.interval)), "every layer due before stop, no more"
    assert np.allclose(np.diff(depth), SPACING, rtol=1e-9), "a gap or an overlap between layers"


def test_a_volume_rate_sets_the_speed_from_the_points_there_are():
    nozzle = resolve(emitter(speed=None, rate=2.0e-4), SPACING, end=1.0)
    assert nozzle.volume_rate == pytest.approx(2.0e-4, rel=1e-12)
    assert nozzle.speed == pytest.approx(2.0e-4 / (len(nozzle.points) * SPACING**2))


def test_capacity_counts_the_seeded_and_every_layer_by_the_end():
    nozzle = resolve(emitter(speed=0.5, stop=0.1), SPACING, end=1.0)
    assert nozzle.layers_due(1.0) == 5  # due at 0, 0.02, ..., 0.08 s; the one at 0.1 s is at stop
    assert capacity([nozzle], 100, end=1.0) == 100 + 5 * len(nozzle.points)
    early = resolve(emitter(speed=0.5), SPACING, end=0.05)
    assert early.layers_due(0.05) == 3  # the run's end closes an emitter with no stop: 0, 0.02, 0.04 s


SCENE = {"scene": {"particle_spacing": SPACING, "domain": {"min": [0, 0, 0], "max": [1, 1, 1]}},
         "fluid": [{"min": [0, 0, 0], "max": [0.1, 0.1, 0.1]}]}


@pytest.mark.parametrize("section, entry, message", [
    ("emitter", {"centre": [0.5, 0.9, 0.5], "normal": [0, 0, 0], "radius": 0.02, "speed": 1.0}, "has no direction"),
    ("emitter", {"centre": [0.5, 0.9, 0.5], "normal": [0, -1, 0], "speed": 1.0}, "exactly one of 'radius'"),
    ("emitter", {"centre": [0.5, 0.9, 0.5], "normal": [0, -1, 0], "radius": 0.02}, "exactly one of 'speed'"),
    ("emitter", {"centre": [0.5, 0.9, 0.5], "normal": [0, -1, 0], "radius": 0.02, "rate": 1e-4, "speed": 1.0},
     "it has both"),
    ("emitter", {"centre": [0.5, 0.9, 0.5], "normal": [0, -1, 0], "size": [0.02], "speed": 1.0},
     "a list of 2 positive numbers"),
    ("emitter", {"centre": [0.5, 0.9, 0.5], "normal": [0, -1, 0], "radius": 0.02, "speed": 1.0, "start": 0.5,
                 "stop": 0.2}, "must come after start"),
    ("sink", {"face": "w+"}, 'one of "x-", "x+"'),
    ("sink", {"min": [0, 0, 0]}, "a box needs both min and max"),
    ("sink", {"min": [0, 0, 0], "max": [1, 1, 1], "face": "x-"}, "not both"),
])
def test_sections_that_cannot_be_are_named(section, entry, message):
    with pytest.raises(SceneError, match=re.escape(message)):
        scene_from_dict({**SCENE, section: [entry]}, "scene.toml")


def test_a_sink_face_is_a_slab_inside_the_domain():
    scene = scene_from_dict({**SCENE, "emitter": [{"centre": [0.5, 0.9, 0.5], "normal": [0, -1, 0],
                                                   "radius": 0.02, "speed": 1.0}], "sink": [{"face": "y-"}]},
                            "scene.toml")
    lower, upper = scene.sinks[0].box_in((0, 0, 0), (1, 1, 1), depth=0.02)
    assert np.allclose(lower, [0, 0, 0]) and np.allclose(upper, [1, 0.02, 1])
