"""voxsph's foundation: what both the voxelizer and the simulator stand on and nothing of either.

errors (every error a user can cause, with its exit code), files (atomic writes, file locks), picture (the
offscreen canvas of `voxelize show` and `simulate render`), and here the tool's version, Warp's quiet start and
the machine's free memory.
"""

__version__ = "0.1.0"


def quiet_warp() -> None:
    """Warp prints its banner and module loads on stdout, which would spoil --json (and a pool's shared stdout)."""
    import warp as wp

    wp.config.quiet = True  # Warp < 1.19
    if hasattr(wp, "LOG_WARNING"):
        wp.config.log_level = wp.LOG_WARNING


def available_host_memory() -> int:
    """Bytes of this machine's memory free for a new allocation (MemAvailable; the free pages elsewhere)."""
    try:
        with open("/proc/meminfo") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    import os
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_AVPHYS_PAGES")
