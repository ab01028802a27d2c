#!/usr/bin/env bash
# Issue 17: several threads a particle in the neighbour passes (simulator/sph/lanes.py) and the instruction cuts
# with them (r passed to the pair, int_at, the column's approximate root), against f346816 (.gpu/head), same call.
#   bash benchmarks/gpu_lanes.sh 1   lanes_check.py (1, 2, 4, 8 lanes against one lane and the CPU); one step by
#                                    kernel at 65k, 262k and 1M for f346816 and lanes 1, 2, 4, 8 (~5 min)
#   bash benchmarks/gpu_lanes.sh 2   validate.py and simulate_bench.py at the default lanes (~2 min)
# Staging: rm -rf .gpu/head && mkdir -p .gpu/head && git archive f346816 simulator voxelizer cli benchmarks foundation | tar x -C .gpu/head
# (then drop its benchmarks/results, link scenes), carry [".gpu/a", ".gpu/head"]: mkdir -p ~/gpu-stage && cp .gpu/a/part00
# ~/gpu-stage/ && cp -rL .gpu/head ~/gpu-stage/; at once carry [".gpu/b"]: bash benchmarks/gpu_lanes.sh 1
source benchmarks/gpu_common.sh
HEAD_TREE=~/gpu-stage/head
[ -e .gpu/b/example_sph.py ] && cp .gpu/b/example_sph.py ~/gpu-stage/   # later calls carry no .gpu/b
breakdown() {  # name, options...
  local name=$1; shift
  timeout 120 python benchmarks/step_breakdown.py --device cuda --steps 100 --sizes 1,4,16 "$@" \
    --out "$R/step-breakdown-$name.json" 2>&1 | quiet | tee "$R/step-breakdown-$name.txt" | grep "particles,"
  pack
}
case "${1:-1}" in
  1) timeout 120 python benchmarks/lanes_check.py --device cuda --lanes 1,2,4,8 --steps 40 \
       --reference benchmarks/results/lanes-reference-cpu.npz --out "$R/lanes-check-cuda.json" 2>&1 | quiet | tail -4
     pack
     (cd "$HEAD_TREE" && breakdown before-lanes)
     for L in 1 2 4 8; do breakdown "lanes$L" --lanes $L; done ;;
  2) timeout 150 python benchmarks/validate.py --device cuda --spacings 0.01,0.005 --tank-spacing 0.01 --tank-end 1 \
       --out "$R/validate-lanes.json" 2>&1 | quiet | tail -4
     pack
     timeout 150 python benchmarks/simulate_bench.py --device cuda --example ~/gpu-stage/example_sph.py \
       --out "$R/simulate-bench-lanes.json" 2>&1 | quiet | tail -10
     pack ;;
esac
ls "$R"
