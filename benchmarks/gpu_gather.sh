#!/usr/bin/env bash
# Issue 17: what the acceleration pass's 3× over its model is made of. One step by kernel at 65k and 1M particles,
# same call, same card: the direct walk against the gathered one (walks.GATHER_SLOTS: list the neighbours within h,
# then fold the pair over the list), register caps (68 registers: 38% occupancy; 64: 50%,
# benchmarks/kernel_resources.py) and fast math. `bash benchmarks/gpu_gather.sh 1` (~3 min on an H100), then
# `... 2`: Nsight Compute on the acceleration pass at 1M, both walks (~4 min). Staging as in gpu_stage.sh's header.
source benchmarks/gpu_common.sh
run() {  # name, options...
  local name=$1; shift
  timeout 150 python benchmarks/step_breakdown.py --device cuda --steps 100 "$@" --out "$R/step-breakdown-$name.json" \
    2>&1 | quiet | tee "$R/step-breakdown-$name.txt" | grep -A3 "particles,"
  pack
}
profile() {  # name, options...
  local name=$1; shift
  timeout 240 ncu --kernel-name regex:acceleration --launch-skip 30 --launch-count 1 --section SpeedOfLight \
    --section Occupancy --section LaunchStats --section WarpStateStats --section MemoryWorkloadAnalysis \
    --section SchedulerStats --section ComputeWorkloadAnalysis --section InstructionStats \
    python benchmarks/step_breakdown.py --device cuda --sizes 16 --steps 5 "$@" --out "$R/ncu-$name.json" \
    > "$R/ncu-$name.txt" 2>&1
  grep -E "Duration|Registers|Achieved Occupancy|Theoretical Occupancy|Memory Throughput|Compute \(SM\)|L1/TEX Hit|L2 Hit|Issued Ipc|Warp Cycles Per Issued|Local" "$R/ncu-$name.txt" | head -24
  pack
}
case "${1:-1}" in
  1) run defaults
     run gather32 --gather-slots 32
     run regs64 --max-registers 64
     run gather32-regs64 --gather-slots 32 --max-registers 64
     run fast-math --fast-math
     run defaults-again ;;
  2) profile defaults
     profile gather32 --gather-slots 32 ;;
  3) run ratio4-defaults --smoothing-ratio 4 --sizes 1,16
     run ratio4-regs64 --smoothing-ratio 4 --sizes 1,16 --max-registers 64
     timeout 120 python benchmarks/emitter_cost.py --device cuda --out "$R/emitter-cost-cuda.json" 2>&1 | quiet | tail -7
     pack ;;
esac
ls "$R"
