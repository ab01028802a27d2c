#!/usr/bin/env bash
# Issue 17, prepared and not yet run: the artificial viscosity without its branch (results/branch-free-av/
# branch-free-av.patch, on 3f8fc1b: approach = min(v_ij · x_ij, 0), so a separating pair adds exactly 0; CPU
# bit-identical by value, `same_results.py`), timed against the tree as it is, at the start and in the flow, where
# a warp runs the branch for nearly every pair anyway (benchmarks/README.md, "the warps diverge"). ~4 min.
# Staging: carry [".gpu/a"]: mkdir -p ~/gpu-stage && cp .gpu/a/part00 ~/gpu-stage/; then carry [".gpu/b"]:
# bash benchmarks/gpu_branch_free.sh
source benchmarks/gpu_common.sh
export PYTHONPATH=~/gpu-site
PATCHED=$(mktemp -d)
cp -r simulator benchmarks scenes cli foundation voxelizer "$PATCHED"/
(cd "$PATCHED" && patch -s -p1 < benchmarks/results/branch-free-av/branch-free-av.patch) || exit 1
breakdown() {  # name, tree, after
  local name=$1 tree=$2 after=$3
  (cd "$tree" && PYTHONPATH=~/gpu-site:$tree timeout 170 python benchmarks/step_breakdown.py --device cuda --steps 100 \
    --sizes 1,16 --after "$after" --out "$R/step-breakdown-$name.json" 2>&1 | quiet \
    | grep "particles after\|acceleration")
  pack
}
for after in 0.6 0; do
  breakdown "branch-$after" "$PWD" $after
  breakdown "branch-free-$after" "$PATCHED" $after
  breakdown "branch-$after-again" "$PWD" $after
  breakdown "branch-free-$after-again" "$PATCHED" $after
done
ls "$R"
