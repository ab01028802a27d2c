#!/usr/bin/env bash
# Issue 17: the swept collision inside the acceleration pass (one launch and a pass less a step), capped at the
# walk's 64 registers (sph_kernels.FUSED_MAX_REGISTERS) and uncapped (118 and a stack frame), against the tree
# before it (.gpu/head), same call: one step by kernel at 65k and 1M; lanes_check.py against the CPU reference.
# Staging: rm -rf .gpu/head && mkdir -p .gpu/head && git archive <before> simulator voxelizer cli benchmarks foundation | tar x -C .gpu/head
# (then rm -rf .gpu/head/benchmarks/results .gpu/head/benchmarks/charts; ln -s ../../scenes .gpu/head/scenes),
# carry [".gpu/a", ".gpu/head"]: mkdir -p ~/gpu-stage && cp .gpu/a/part00 ~/gpu-stage/ && cp -rL .gpu/head ~/gpu-stage/;
# at once carry [".gpu/b"]: bash benchmarks/gpu_fused_collision.sh
source benchmarks/gpu_common.sh
HEAD_TREE=~/gpu-stage/head
breakdown() {  # name, then the command's python (default: python)
  local name=$1; shift
  timeout 110 ${@:-python} benchmarks/step_breakdown.py --device cuda --steps 100 --sizes 1,16 \
    --out "$R/step-breakdown-$name.json" 2>&1 | quiet | tee "$R/step-breakdown-$name.txt" \
    | grep "particles after\|acceleration\|collide"
  pack
}
(cd "$HEAD_TREE" && breakdown before-fused)
breakdown fused64
breakdown fused-uncapped python benchmarks/with_constant.py simulator.sph.sph_kernels.FUSED_MAX_REGISTERS=None
(cd "$HEAD_TREE" && breakdown before-fused-again)
breakdown fused64-again
timeout 100 python benchmarks/lanes_check.py --device cuda --lanes 1,2 --steps 40 \
  --reference benchmarks/results/lanes-reference-cpu.npz --out "$R/lanes-check-fused.json" 2>&1 | quiet | tail -4
pack
ls "$R"
