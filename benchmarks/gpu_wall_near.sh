#!/usr/bin/env bash
# Issue 17: particles far from every wall skip the walk over the wall samples (a flag per wall cell of h,
# wall_kernels.mark_cells_near_samples) in the acceleration and density-rate passes, against a56d67f's tree
# (.gpu/head), same call: one step by kernel at 65k and 1M, before / after / before / after; lanes_check.py
# against the CPU reference (~4 min).
# Staging: rm -rf .gpu/head && mkdir -p .gpu/head && git archive a56d67f simulator voxelizer cli benchmarks foundation | tar x -C .gpu/head
# (then rm -rf .gpu/head/benchmarks/results .gpu/head/benchmarks/charts; ln -s ../../scenes .gpu/head/scenes),
# carry [".gpu/a", ".gpu/head"]: mkdir -p ~/gpu-stage && cp .gpu/a/part00 ~/gpu-stage/ && cp -rL .gpu/head ~/gpu-stage/;
# at once carry [".gpu/b"]: bash benchmarks/gpu_wall_near.sh
source benchmarks/gpu_common.sh
HEAD_TREE=~/gpu-stage/head
breakdown() {  # name, options...
  local name=$1; shift
  timeout 120 python benchmarks/step_breakdown.py --device cuda --steps 100 --sizes 1,16 "$@" \
    --out "$R/step-breakdown-$name.json" 2>&1 | quiet | tee "$R/step-breakdown-$name.txt" | grep "particles,\|acceleration\|density_rate"
  pack
}
(cd "$HEAD_TREE" && breakdown before-wall-near)
breakdown wall-near
(cd "$HEAD_TREE" && breakdown before-wall-near-again)
breakdown wall-near-again
timeout 120 python benchmarks/lanes_check.py --device cuda --lanes 1,2 --steps 40 \
  --reference benchmarks/results/lanes-reference-cpu.npz --out "$R/lanes-check-wall-near.json" 2>&1 | quiet | tail -4
pack
ls "$R"
