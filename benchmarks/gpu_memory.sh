#!/usr/bin/env bash
# Issue 17's memory changes (session of 2026-12-25, 12:12-) on the GPU, against 0f629bd (before them), same card,
# same call: δ-SPH's rate and the gradient's traces in the spare densities, the sort without a rank array and
# with one id array (+2 launches), the wall samples' table two-level with TWO_LEVEL. First the two-level table's
# sort against the dense one's on the GPU (two_level_check.py, whose particle check was rewritten after its last
# GPU run), then a step at 65,536 and 1M particles, at the start and in the flow, each tree twice alternating,
# and the two-level tables on the new tree; each row says the bytes a particle it held. ~5 min.
# Needs the old tree in .gpu/job/before, made here with
#   mkdir -p .gpu/job/before && git archive 0f629bd simulator voxelizer cli benchmarks scenes foundation batch \
#     | tar -x -C .gpu/job/before
# Staging: carry [".gpu/a"]: mkdir -p ~/gpu-stage && cp .gpu/a/part00 ~/gpu-stage/; then carry [".gpu/b", ".gpu/job"]:
#   bash benchmarks/gpu_memory.sh
source benchmarks/gpu_common.sh
NOW=$PWD
BEFORE=$PWD/.gpu/job/before
(PYTHONPATH=~/gpu-site:$NOW python benchmarks/two_level_check.py --device cuda 2>&1 | quiet \
  | tee "$R/two-level-check.txt" | grep -v "^$")
pack
breakdown() {  # name, tree, TWO_LEVEL, after
  (cd "$2" && PYTHONPATH=~/gpu-site:$2 timeout 150 python benchmarks/with_constant.py \
    simulator.sph.neighbors.TWO_LEVEL=$3 benchmarks/step_breakdown.py --device cuda --steps 100 --sizes 1,16 \
    --after "$4" --out "$R/step-breakdown-$1.json" 2>&1 | quiet | grep "particles after" | sed "s/^/$1: /")
  pack
}
for after in 0.6 0; do
  breakdown "now-$after" "$NOW" False $after
  breakdown "before-$after" "$BEFORE" False $after
  breakdown "now-two-level-$after" "$NOW" True $after
  breakdown "now-$after-again" "$NOW" False $after
  breakdown "before-$after-again" "$BEFORE" False $after
done
ls "$R"
