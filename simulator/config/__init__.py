"""The simulator's part of a scene file and its numerical choices (below every other simulator package: it
imports only foundation and the voxelizer's scene geometry)."""

from .flows import Emitter, Sink, emitters_from
from .observations import Gauge, Probe
from .scene import SCHEMA, Scene, load_observations, load_scene, override_keys, scene_from_dict

__all__ = ["Emitter", "Gauge", "Probe", "SCHEMA", "Scene", "Sink", "emitters_from", "load_observations",
           "load_scene", "override_keys", "scene_from_dict"]
