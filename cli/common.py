"""What both command groups share: quiet Warp, user errors as one line and an exit code, a stage progress bar."""

from __future__ import annotations

import contextlib
import errno
import json
import math
import sys
import warnings
from pathlib import Path

import click

from foundation import quiet_warp  # noqa: F401  (re-exported for the command groups)
from foundation.errors import EXIT_CODES, InputFileError, OptionError, ResourceError, VoxsphError


class PositiveNumber(click.ParamType):
    """A finite number > 0 (click's FloatRange lets nan and inf through: nan compares false with every bound)."""

    name = "number"

    def convert(self, value, param, ctx):
        try:
            number = float(value)
        except (TypeError, ValueError):
            self.fail(f"{value!r} is not a number", param, ctx)
        if not (math.isfinite(number) and number > 0):
            self.fail(f"{value} is not allowed: a finite number > 0", param, ctx)
        return number


POSITIVE_NUMBER = PositiveNumber()


def exit_codes_epilog() -> str:
    return "Exit codes: " + "; ".join(f"{code} {what}" for code, what in sorted(EXIT_CODES.items()))


@contextlib.contextmanager
def user_errors():
    """Turn library errors into `error: ...` on stderr and their exit code; warnings into `warning: ...`."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            yield
        except VoxsphError as exc:
            _flush(caught)
            click.echo(f"error: {exc}", err=True)
            sys.exit(exc.exit_code)
        except KeyboardInterrupt:
            click.echo("interrupted", err=True)
            sys.exit(130)
        except OSError as exc:  # the file system's refusals (full disk, a path that cannot be): a line, no traceback
            _flush(caught)
            full = exc.errno in (errno.ENOSPC, errno.EFBIG, errno.EDQUOT)
            where = f"{exc.filename}: " if exc.filename else "writing failed: " if full else ""
            click.echo(f"error: {where}{exc.strerror or exc}" + (" (the disk is full or a file-size limit reached)"
                                                               if full else ""), err=True)
            sys.exit(ResourceError.exit_code if full else InputFileError.exit_code)
        _flush(caught)


def _flush(caught) -> None:
    for w in caught:
        # ResourceWarnings are the libraries' housekeeping (a Dask socket closed late), not the user's business
        if not issubclass(w.category, (DeprecationWarning, ResourceWarning)):
            click.echo(f"warning: {w.message}", err=True)
    caught.clear()


class StageBar:
    """A progress bar over named stages on stderr; silent when stderr is not a terminal."""

    def __init__(self, total: int):
        from tqdm import tqdm

        self._bar = tqdm(total=total, file=sys.stderr, disable=not sys.stderr.isatty(), leave=False,
                         bar_format="{desc} |{bar}| {n_fmt}/{total_fmt} [{elapsed}]")
        self._started = False

    def __call__(self, name: str) -> None:
        if self._started:
            self._bar.update(1)
        self._started = True
        self._bar.set_description_str(name)

    def close(self) -> None:
        self._bar.close()


def print_json(data) -> None:
    click.echo(json.dumps(data, indent=2, sort_keys=True))


def check_device(device: str | None) -> None:
    """Refuse a --device this machine does not have before anything runs (exit 2, one line naming what is here),
    instead of Warp's traceback from deep inside the first kernel launch. None: Warp's default, always fine."""
    if device is None:
        return
    import warp as wp

    wp.init()
    present = [d.alias for d in wp.get_devices()]
    if device in present or (device == "cuda" and any(d.startswith("cuda:") for d in present)):
        return
    raise OptionError(f"--device {device}: not on this machine; present: {', '.join(present)} "
                      "(cpu, cuda or cuda:N)")


def parse_settings(settings) -> dict:
    """--set KEY=VALUE items as scene overrides {dotted key: value}: VALUE is read as a TOML value (0.002, 200,
    [0.2, 0.4, 0.1], true, "uniform"), and a bare word that is no TOML value as a string (uniform)."""
    import tomllib

    out = {}
    for item in settings:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise OptionError(f"--set {item!r}: expected KEY=VALUE, e.g. physics.viscosity=0.002")
        try:
            out[key.strip()] = tomllib.loads(f"v = {text.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            out[key.strip()] = text.strip()
    return out


# options several commands share, each written once (the help says what the option means to that command)
DEVICE_HELP = "Warp device: cpu, cuda, cuda:N (default: CUDA where present)."


def device_option(help_text: str = DEVICE_HELP):
    return click.option("--device", default=None, help=help_text)


def cache_dir_option(help_text: str):
    """--cache-dir: the voxel files' cache, also $VOXSPH_CACHE."""
    return click.option("--cache-dir", type=click.Path(path_type=Path, file_okay=False), envvar="VOXSPH_CACHE",
                        help=help_text)


def run_file_argument():
    return click.argument("run_path", metavar="RUN.h5", type=click.Path(path_type=Path))


def frame_options(frame_help: str, frames_help: str):
    """--frame N and --frames A:B[:STEP] (as `frame_range`): which frames of a run a command reads."""
    def apply(command):
        command = click.option("--frames", "frame_range", metavar="A:B[:STEP]", help=frames_help)(command)
        return click.option("--frame", type=int, help=frame_help)(command)
    return apply


def frames_output_option(example: str, also: str = ""):
    """-o DIR|PATTERN of a command that writes a file per frame; `example` a pattern, `also` what else it takes."""
    return click.option("-o", "--output", required=True, metavar="DIR|PATTERN",
                        help="A folder (files <RUN stem>_<frame>.<format>), a pattern with {frame} such as "
                             f"{example}, or one file for one frame.{also}")


class ToolGroup(click.Group):
    """A command group whose commands all end their --help with the exit codes."""

    def command(self, *args, **kwargs):
        kwargs.setdefault("epilog", exit_codes_epilog())
        return super().command(*args, **kwargs)


def tool_group(function):
    """The `voxelize` / `simulate` group: its commands' help ends with the exit codes; --version names voxsph."""
    group = click.group(cls=ToolGroup, epilog=exit_codes_epilog())(function)
    return click.version_option(package_name="voxsph")(group)
