#!/usr/bin/env bash
# Issue 15: does Lobovský's impact time converge to the experiment with resolution? The dam break at 0.00125
# (13.8M particles) to t √(g/H) = 5.6 (past the plateau window), defaults, frames at 5/s (~6 min on an H100).
# Staging: carry [".gpu/a"]: mkdir -p ~/gpu-stage && cp .gpu/a/part00 ~/gpu-stage/; then carry [".gpu/b"]:
# bash benchmarks/gpu_lobovsky_fine.sh
source benchmarks/gpu_common.sh
export PYTHONPATH=~/gpu-site:$PWD
timeout 540 python benchmarks/lobovsky.py --device cuda --spacings 0.00125 --end-time 0.98 --output-rate 5 \
  --out "$R/lobovsky-cuda-0.00125.json" --chart "$R/lobovsky-cuda-0.00125.png" 2>&1 | quiet | tail -12
pack
ls "$R"
