#!/usr/bin/env bash
# Issue 17: the gathered walk (walks.GATHER_SLOTS: list the neighbours within h, then fold the pair over the list)
# against the direct walk, one step by kernel at 65k and 1M particles, same call, same card; then support 4
# spacings. `bash benchmarks/gpu_gather.sh [part]`: part 1 (~4 min on an H100), part 2 (~4 min). Staging as in
# gpu_stage.sh's header (a warm machine needs none).
source benchmarks/gpu_common.sh
run() {  # name, options...
  local name=$1; shift
  timeout 150 python benchmarks/step_breakdown.py --device cuda --steps 100 "$@" --out "$R/step-breakdown-$name.json" \
    2>&1 | quiet | tee "$R/step-breakdown-$name.txt" | grep -A4 "particles,"
  pack
}
if [ "${1:-1}" = 1 ]; then
  run defaults
  run gather32 --gather-slots 32
  run gather16 --gather-slots 16
else
  run gather48 --gather-slots 48
  run ratio4-defaults --smoothing-ratio 4 --sizes 1,16
  run ratio4-gather32 --smoothing-ratio 4 --sizes 1,16 --gather-slots 32
  run defaults-again
fi
ls "$R"
