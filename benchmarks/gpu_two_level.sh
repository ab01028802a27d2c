#!/usr/bin/env bash
# Issue 17: the fluid's cell table in two levels (neighbors.TWO_LEVEL: each column's first slot, each cell's
# 16-bit offset in its column; CPU bit-identical, `same_results.py`) against the dense one, at the start and in
# the flow, 65,536 and 1M particles, with the bytes a particle each holds; first its sort against the dense one's
# on the GPU (two_level_check.py: scan_columns runs a block a column there, one lane on the CPU). ~3 min.
# Staging: carry [".gpu/a"]: mkdir -p ~/gpu-stage && cp .gpu/a/part00 ~/gpu-stage/; then carry [".gpu/b"]:
# bash benchmarks/gpu_two_level.sh
source benchmarks/gpu_common.sh
export PYTHONPATH=~/gpu-site:$PWD
python benchmarks/two_level_check.py --device cuda 2>&1 | quiet | tee "$R/two-level-check.txt" | grep -v "^$"
breakdown() {  # name, TWO_LEVEL, after
  timeout 170 python benchmarks/with_constant.py simulator.sph.neighbors.TWO_LEVEL=$2 benchmarks/step_breakdown.py \
    --device cuda --steps 100 --sizes 1,16 --after "$3" --out "$R/step-breakdown-$1.json" 2>&1 | quiet \
    | grep "particles after\|acceleration\|density_rate"
  pack
}
for after in 0.6 0; do
  breakdown "dense-$after" False $after
  breakdown "two-level-$after" True $after
  breakdown "dense-$after-again" False $after
  breakdown "two-level-$after-again" True $after
done
ls "$R"
