#!/usr/bin/env bash
# Issue 17: cost from 65,536 to 100M particles (scaling.py), then one step by kernel at support 4 spacings, as one
# device call. Staging as in gpu_walks.sh (carry [".gpu/b"] for the second call; warm machine: nothing to stage).
# Everything lands in $OUT/results.tgz.
source benchmarks/gpu_common.sh
( while sleep 20; do pack; done ) &   # a call cut short still brings back the sizes done
timeout 480 python benchmarks/scaling.py --device cuda --out "$R/scaling-cuda.json" --chart "$R/scaling.png" 2>&1 \
  | grep -v -i "warn\|^Module"
pack
timeout 90 python benchmarks/step_breakdown.py --device cuda --sizes 16,76.3 --smoothing-ratio 4 --steps 20 \
  --out "$R/step-breakdown-h4.json" 2>&1 | grep -v -i "warn\|^Module" | head -12
kill %1 2>/dev/null
pack
ls "$R"
