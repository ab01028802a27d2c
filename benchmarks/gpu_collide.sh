#!/usr/bin/env bash
# Issue 17: the swept collision's early exit for a step that stays in its voxel (collision_kernels.first_solid_along)
# against ac46ab8 (.gpu/head), same call: one step by kernel at 65k, 262k and 1M, this tree between two runs of the
# one before; then validate.py and simulate_bench.py at the defaults (~4 min).
# Staging: as gpu_lanes.sh's, with ac46ab8; then carry [".gpu/b"]: bash benchmarks/gpu_collide.sh
source benchmarks/gpu_common.sh
HEAD_TREE=~/gpu-stage/head
[ -e .gpu/b/example_sph.py ] && cp .gpu/b/example_sph.py ~/gpu-stage/
breakdown() {  # name, options...
  local name=$1; shift
  timeout 120 python benchmarks/step_breakdown.py --device cuda --steps 100 --sizes 1,4,16 "$@" \
    --out "$R/step-breakdown-$name.json" 2>&1 | quiet | tee "$R/step-breakdown-$name.txt" | grep "particles,\|collide"
  pack
}
(cd "$HEAD_TREE" && breakdown before-collide)
breakdown collide
(cd "$HEAD_TREE" && breakdown before-collide-again)
timeout 120 python benchmarks/validate.py --device cuda --spacings 0.01,0.005 --tank-spacing 0.01 --tank-end 1 \
  --out "$R/validate-collide.json" 2>&1 | quiet | tail -3
pack
timeout 150 python benchmarks/simulate_bench.py --device cuda --example ~/gpu-stage/example_sph.py \
  --out "$R/simulate-bench-collide.json" 2>&1 | quiet | tail -10
pack
ls "$R"
