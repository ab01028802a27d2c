"""Registers and stack frame of the step's neighbour kernels as the GPU would run them, without a GPU: each kernel
compiled for an architecture (default sm_90, the H100 and H200) by the NVRTC inside the Warp wheel, and the counts
read from the cubin (its ELF `.nv.info` attributes), with the occupancy they allow at Warp's block of 256 threads.

Why: the device is scarce; a kernel's registers (occupancy) and stack frame (local memory, a copy per call) show
on the CPU whether a rewrite of a walk can pay before a device call measures it.

    python benchmarks/kernel_resources.py
    python benchmarks/kernel_resources.py --fast-math --max-registers 64
    python benchmarks/kernel_resources.py --lanes 4
"""

from __future__ import annotations

import argparse
import json
import struct
import tempfile
from pathlib import Path

from common import ROOT  # noqa: E402  (puts the repository on sys.path, quiets Warp)

import warp as wp  # noqa: E402

#: EIATTR codes of the cubin's .nv.info section (CUDA's ELF attributes) this script reads
ATTRIBUTES = {0x2F: "registers", 0x11: "frame_bytes"}
REGISTERS_PER_SM, WARPS_PER_SM, BLOCK = 65536, 64, 256


def kernel_attributes(cubin: bytes) -> dict:
    """{kernel name: {"registers", "frame_bytes"}} from a cubin (ELF64, little-endian)."""
    section_offset, = struct.unpack_from("<Q", cubin, 0x28)
    entry_size, count, names_index = struct.unpack_from("<HHH", cubin, 0x3A)
    sections = [struct.unpack_from("<IIQQQQIIQQ", cubin, section_offset + i * entry_size) for i in range(count)]

    def string(table, offset):
        start = sections[table][4] + offset
        return cubin[start:cubin.index(b"\0", start)].decode()

    symbols = next(s for s in sections if s[1] == 2)  # SHT_SYMTAB
    symbol_names = symbols[6]

    def symbol(index):
        return string(symbol_names, struct.unpack_from("<I", cubin, symbols[4] + index * 24)[0])

    found: dict = {}
    for name, _, _, _, offset, size, *_ in sections:
        if not string(names_index, name).startswith(".nv.info"):
            continue
        at, end = offset, offset + size
        while at < end:
            form, attribute = cubin[at], cubin[at + 1]
            at += 2
            if form == 4:  # EIFMT_SVAL: a size, then (symbol, value) for the attributes read here
                length, = struct.unpack_from("<H", cubin, at)
                if attribute in ATTRIBUTES and length == 8:
                    index, value = struct.unpack_from("<II", cubin, at + 2)
                    found.setdefault(symbol(index), {})[ATTRIBUTES[attribute]] = value
                at += 2 + length
            elif form == 3:  # EIFMT_HVAL
                at += 2
            elif form == 2:  # EIFMT_BVAL
                at += 1
    return {name: values for name, values in found.items() if "backward" not in name and "registers" in values}


def occupancy(registers: int) -> float:
    """Resident warps over the SM's 64 at blocks of 256 threads (registers allocated per warp in units of 256)."""
    per_warp = -(-registers * 32 // 256) * 256
    blocks = REGISTERS_PER_SM // (per_warp * BLOCK // 32)
    return min(blocks * BLOCK // 32, WARPS_PER_SM) / WARPS_PER_SM


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--arch", type=int, default=90)
    parser.add_argument("--method", default="sorted")
    parser.add_argument("--fast-math", action="store_true")
    parser.add_argument("--max-registers", type=int, default=None)
    parser.add_argument("--lanes", type=int, default=1, help="threads a particle (simulator/sph/lanes.py)")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    from simulator.sph import walks

    if args.fast_math:
        walks.KERNEL_SETTINGS["module_options"] = {"fast_math": True}
    if args.max_registers:
        walks.KERNEL_SETTINGS["cuda_max_registers"] = args.max_registers
    wp.init()
    from simulator.sph import continuity_kernels, sph_kernels, wall_kernels

    walls = "sorted_columns" if args.method == "sorted_columns" else "sorted"  # the two-level tables go together
    kernels = {"acceleration": sph_kernels.acceleration_kernel(args.method, args.lanes, False, walls),
               "acceleration_collide": sph_kernels.acceleration_kernel(args.method, args.lanes, True, walls),
               "density_rate": continuity_kernels.density_rate_kernel(args.method, args.lanes, walls),
               "wall_density": wall_kernels.wall_density_kernel(args.method, args.lanes)}
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, kernel in kernels.items():
            out = Path(tmp) / name
            kernel.module._compile(device=None, output_dir=str(out), output_arch=args.arch, use_ptx=False)
            for cubin in out.glob("*.cubin"):
                for values in kernel_attributes(cubin.read_bytes()).values():
                    rows.append({"kernel": name, "frame_bytes": 0, **values, "occupancy": occupancy(values["registers"])})
    for r in rows:
        print(f"{r['kernel']:<14} {r['registers']:4d} registers  {r['frame_bytes']:5d} B stack frame  "
              f"occupancy {100 * r['occupancy']:.0f}% (sm_{args.arch}, blocks of {BLOCK})")
    out = args.out or ROOT / "benchmarks/results/kernel-resources.json"
    out.write_text(json.dumps({"arch": args.arch, "warp": wp.__version__, "options": {k: v for k, v in vars(args).items()
                                                                                    if k != "out"}, "rows": rows}, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
