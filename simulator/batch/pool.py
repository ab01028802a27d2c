"""Where a sweep's cases run: a local pool of Dask worker processes pinned to devices, or an existing cluster.

Local pool: one worker per visible CUDA card, each started with CUDA_VISIBLE_DEVICES set to its card alone, so
that inside the worker the card is `cuda:0` and a case runs there exactly as on a one-GPU machine; without CUDA,
N single-threaded CPU workers (Warp's CPU kernels run on one core each). An existing cluster (`--scheduler`)
keeps the devices its workers were started with (docs/sweep-format.md, batch/README.md).
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import os
from pathlib import Path

from foundation.errors import VoxsphError


class PoolError(VoxsphError):
    """The pool cannot be set up as asked: no CUDA card for --device cuda, a scheduler that does not answer."""

    exit_code = 2


@dataclasses.dataclass(frozen=True)
class WorkerSlot:
    """One process of the local pool. name: the Dask worker name. env: variables set before it starts
    (CUDA_VISIBLE_DEVICES pins it to one card before CUDA initializes). device: the Warp device its cases use."""

    name: str
    env: dict
    device: str


def visible_cards(cuda_count: int, visible: str | None) -> list:
    """The card ids this process may hand out: CUDA_VISIBLE_DEVICES' entries (ids or UUIDs) when it is set,
    else 0 .. cuda_count - 1. A worker given one of them sees that card alone."""
    if visible is not None:
        return [card.strip() for card in visible.split(",") if card.strip()][:cuda_count]
    return [str(i) for i in range(cuda_count)]


def plan_workers(device: str | None = None, workers: int | None = None, *, cuda_count: int | None = None,
                 visible: str | None = None) -> list:
    """The local pool's workers.

    device None: CUDA when a card is visible, else the CPU. "cuda": one worker per visible card (`workers`
    more round-robin over the cards, fewer leave cards idle). "cuda:N": `workers` (default 1) on card N.
    "cpu": `workers` processes (default: the cores this process may use). cuda_count and visible default to
    Warp's count and $CUDA_VISIBLE_DEVICES; tests pass them. Raises PoolError.
    """
    if workers is not None and workers < 1:
        raise PoolError(f"--workers {workers}: need at least one worker")
    if cuda_count is None:
        cuda_count = _cuda_count() if device != "cpu" else 0
    if visible is None:
        visible = os.environ.get("CUDA_VISIBLE_DEVICES")
    if device is None:
        device = "cuda" if cuda_count else "cpu"
    if device == "cpu":
        count = workers or len(os.sched_getaffinity(0))
        # hide the cards: a CPU worker should not initialize (and hold memory on) any of them
        return [WorkerSlot(f"cpu-{i}", {"CUDA_VISIBLE_DEVICES": ""}, "cpu") for i in range(count)]
    cards = visible_cards(cuda_count, visible)
    if device == "cuda":
        chosen = [cards[i % len(cards)] for i in range(workers or len(cards))] if cards else []
    elif device.startswith("cuda:") and device[5:].isdigit():
        ordinal = int(device[5:])
        chosen = [cards[ordinal]] * (workers or 1) if ordinal < len(cards) else []
    else:
        raise PoolError(f"--device {device}: expected cpu, cuda or cuda:N")
    if not chosen:
        raise PoolError(f"--device {device}: {len(cards)} CUDA device(s) visible here")
    return [WorkerSlot(f"gpu-{card}-{i}", {"CUDA_VISIBLE_DEVICES": card}, "cuda:0") for i, card in enumerate(chosen)]


def _cuda_count() -> int:
    import warp as wp

    wp.config.quiet = True
    return wp.get_cuda_device_count()


@contextlib.contextmanager
def open_client(scheduler: str | None = None, slots: list | None = None):
    """A dask.distributed Client: to `scheduler` (an address such as tcp://host:8786, or a scheduler file
    written by `dask scheduler --scheduler-file`), else to a local pool started with `slots` and closed after."""
    from distributed import Client, Nanny, Scheduler, SpecCluster

    if scheduler:
        try:
            if Path(scheduler).is_file():
                client = Client(scheduler_file=scheduler, timeout="30s")
            else:
                client = Client(scheduler, timeout="30s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise PoolError(f"--scheduler {scheduler}: cannot connect: {exc}") from None
        with client:
            yield client
        return
    workers = {
        slot.name: {"cls": Nanny, "options": {
            "nthreads": 1, "env": slot.env, "host": "127.0.0.1",
            # no memory cap: a share of the host's memory would let the nanny kill a large run that fits
            "memory_limit": 0, "silence_logs": logging.WARNING}}
        for slot in slots
    }
    spec = {"cls": Scheduler, "options": {"host": "127.0.0.1", "dashboard": False,
                                         # any free port: a busy 8787 would warn on every run
                                         "dashboard_address": "127.0.0.1:0"}}
    with SpecCluster(workers=workers, scheduler=spec, silence_logs=logging.WARNING) as cluster, Client(cluster) as client:
        yield client
