"""Errors a user can cause, each with the exit code the command line maps it to.

The library raises these; the CLI turns them into one-line messages and exit codes, never a traceback.
"""


class VoxsphError(Exception):
    """Base of every error caused by input rather than by a bug. `exit_code` is what the CLI returns."""

    exit_code = 1


class OptionError(VoxsphError):
    """An option's value does not fit the input or this install: a frame the run lacks, a picture size out of
    range, an output type that cannot be written here."""

    exit_code = 2


class InputFileError(VoxsphError):
    """A file is missing, unreadable, or not in a format we read."""

    exit_code = 3


class GeometryError(VoxsphError):
    """The geometry cannot be voxelized: empty, zero volume, NaN or Inf coordinates."""

    exit_code = 4


class ResourceError(VoxsphError):
    """The requested grid needs more memory than the machine has."""

    exit_code = 5


class SceneError(VoxsphError):
    """A scene file has an unknown key, a wrong type or an impossible value."""

    exit_code = 6


class VoxFileError(VoxsphError):
    """A .vox file is damaged (checksum), truncated, or of a format version we do not read."""

    exit_code = 7


class RunFileError(VoxsphError):
    """A trajectory file is damaged: datasets missing or of the wrong shape, chunks that cannot be read."""

    exit_code = 7


class SimulationError(VoxsphError):
    """The simulation diverged (NaN/Inf, faster than sound, absurd compression); earlier frames are kept."""

    exit_code = 8


EXIT_CODES = {
    0: "success",
    1: "other error",
    2: "bad command-line usage",
    InputFileError.exit_code: "input file missing, unreadable or of an unknown format",
    GeometryError.exit_code: "geometry unusable (empty, zero volume, NaN/Inf coordinates)",
    ResourceError.exit_code: "too large: a grid or the particles for memory, a grid over 2³¹ voxels, a full disk",
    SceneError.exit_code: "scene file invalid (unknown key, wrong type, impossible value)",
    VoxFileError.exit_code: ".vox or trajectory file damaged, truncated or of an unsupported version",
    SimulationError.exit_code: "simulation diverged (NaN/Inf, faster than sound; earlier frames kept)",
}
