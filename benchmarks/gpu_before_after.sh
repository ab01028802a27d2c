#!/usr/bin/env bash
# Cost per step now and at a42477c (before issue 14's observers and the shared wall push), same card, same call.
# Needs a warm device after benchmarks/gpu_probes.sh, and the old tree in .gpu/job/before, made here with
#   mkdir -p .gpu/job/before && git archive a42477c simulator voxelizer cli benchmarks scenes | tar -x -C .gpu/job/before
#   run(carry [".gpu/job"]):  bash benchmarks/gpu_before_after.sh
set -u
export PYTHONPATH=~/gpu-site:$PWD
nvidia-smi --query-gpu=name --format=csv,noheader | tee "$OUT/card-before-after.txt"
for tree in now before; do
  dir=$PWD; [ "$tree" = before ] && dir=$PWD/.gpu/job/before
  (cd "$dir" && PYTHONPATH=~/gpu-site:$dir timeout 200 python benchmarks/simulate_bench.py --device cuda --sizes 16 \
     --steps 200 --out "$OUT/simulate-cuda-$tree.json" 2>&1 | grep -v -i warn | tail -6)
done
ls "$OUT"
