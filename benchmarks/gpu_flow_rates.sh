#!/usr/bin/env bash
# Issue 17: the flow's pair rates where the published figures are (support 4 spacings, 5M particles), and two
# lanes a particle in the flow at 1M (divergence, benchmarks/README.md "Why the flow's step is slower"). ~4 min.
# Staging: carry [".gpu/a"]: mkdir -p ~/gpu-stage && cp .gpu/a/part00 ~/gpu-stage/; then carry [".gpu/b"]:
# bash benchmarks/gpu_flow_rates.sh
source benchmarks/gpu_common.sh
export PYTHONPATH=~/gpu-site:$PWD
breakdown() {  # name, options...
  local name=$1; shift
  timeout 200 python benchmarks/step_breakdown.py --device cuda --steps 50 "$@" --out "$R/step-breakdown-$name.json" \
    2>&1 | quiet | grep "particles after\|acceleration\|density_rate\|wall_density"
  pack
}
breakdown flow-0.6-ratio4 --sizes 16 --after 0.6 --smoothing-ratio 4
breakdown flow-0.6-lanes2 --sizes 16 --after 0.6 --lanes 2
breakdown start-ratio4 --sizes 16 --smoothing-ratio 4
breakdown flow-0.6-5m --sizes 76 --after 0.6
ls "$R"
