#!/usr/bin/env bash
# Issue 14's probe cost after the column-parallel sums, and issue 15's density diffusion on the GPU, as one device
# call (run from the repository root on the GPU machine, after the device README's two staging calls):
#   ../shared/gpu/make-parts pytest pluggy iniconfig networkx      # here, once
#   run(carry [".gpu/a"]):  mkdir -p ~/gpu-stage && cp .gpu/a/part00 ~/gpu-stage/
#   run(carry [".gpu/b"]):  bash benchmarks/gpu_remedies.sh
# ~6 min on an H100/H200. Results land in $OUT.
set -u
[ -d ~/gpu-site/warp ] || bash .gpu/b/install.sh
export PYTHONPATH=~/gpu-site:$PWD
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader | tee "$OUT/card.txt"
timeout 100 python -m pytest -q -p no:cacheprovider tests/test_probes.py -k cuda 2>&1 | tail -3 | tee "$OUT/cuda-tests.txt"
timeout 150 python benchmarks/probe_bench.py --device cuda --what cost --repeats 3 --out "$OUT/probes-cuda.json" 2>&1 \
  | grep -v -i warn | tail -7
timeout 150 python benchmarks/remedy_cost.py --device cuda --repeats 3 --out "$OUT/remedy-cost-cuda.json" 2>&1 \
  | grep -v -i warn | tail -4
timeout 90 python benchmarks/validate.py --device cuda --spacings 0.005 --tank-end 0 --density-diffusion 0 \
  --initial-density uniform --out "$OUT/validate-cuda-before.json" 2>&1 | grep -v -i warn | tail -2
timeout 90 python benchmarks/validate.py --device cuda --spacings 0.005 --tank-end 0 \
  --out "$OUT/validate-cuda-after.json" 2>&1 | grep -v -i warn | tail -2
timeout 120 python benchmarks/lobovsky.py --device cuda --spacings 0.005 --out "$OUT/lobovsky-cuda.json" \
  --chart "$OUT/lobovsky-cuda.png" 2>&1 | grep -v -i warn | tail -5
ls "$OUT"
