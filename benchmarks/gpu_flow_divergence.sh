#!/usr/bin/env bash
# Issue 17: why the step at 1M particles takes 2.3× as long in the flow (after 0.6 s) as at the start. One call:
# the step by kernel at the start and in the flow, the direct walk against the gathered one (walks.GATHER_SLOTS:
# list the neighbours within h, then fold the pair over the list), then Nsight Compute on the acceleration and
# density-rate passes (threads active a warp instruction, branch uniformity, cache hits, stalls), both walks.
# `... 3` and `4`: the gathered walk slab by slab of the stencil (16 or 24 slots, the wall samples' walks gathered or not);
# `... 5`: its list in shared memory (walks.GATHER_SHARED). Every gathered variant lost (benchmarks/README.md) and was
# removed after 66f4281: run them in that commit's tree (`git worktree add /tmp/gathered 66f4281`); later trees
# have no GATHER_* constants, so there the variants would time the direct walk under the gathered names.
# Staging: carry [".gpu/a"]: mkdir -p ~/gpu-stage && cp .gpu/a/part00 ~/gpu-stage/; then carry [".gpu/b"]:
# bash benchmarks/gpu_flow_divergence.sh
source benchmarks/gpu_common.sh
export PYTHONPATH=~/gpu-site:$PWD
breakdown() {  # name, after, [GATHER_SLOTS, [GATHER_WALLS, [GATHER_SHARED]]]
  local name=$1 after=$2 slots=${3:-0} walls=${4:-True} shared=${5:-False}
  timeout 170 python benchmarks/with_constant.py simulator.sph.walks.GATHER_SLOTS=$slots \
    benchmarks/with_constant.py simulator.sph.walks.GATHER_WALLS=$walls \
    benchmarks/with_constant.py simulator.sph.walks.GATHER_SHARED=$shared benchmarks/step_breakdown.py \
    --device cuda --steps 100 --sizes 1,16 --after "$after" --out "$R/step-breakdown-$name.json" 2>&1 | quiet \
    | grep "particles after\|acceleration\|density_rate\|wall_density"
  pack
}
profile() {  # name, after, [GATHER_SLOTS]
  local name=$1 after=$2 slots=${3:-0}
  timeout 150 ncu --profile-from-start off --kernel-name regex:"acceleration|density_rate" --launch-count 2 \
    --section SpeedOfLight --section Occupancy --section LaunchStats --section WarpStateStats \
    --section MemoryWorkloadAnalysis --section SchedulerStats --section InstructionStats \
    --metrics smsp__thread_inst_executed_per_inst_executed.ratio,smsp__sass_average_branch_targets_threads_uniform.pct,smsp__inst_executed.sum,smsp__thread_inst_executed.sum,l1tex__t_sector_hit_rate.pct,lts__t_sector_hit_rate.pct \
    python benchmarks/with_constant.py simulator.sph.walks.GATHER_SLOTS=$slots benchmarks/flow_profile.py \
    --device cuda --after "$after" > "$R/ncu-$name.txt" 2>&1
  grep -E "acceleration|density_rate|Duration|Registers Per|Achieved Occupancy|Compute \(SM\) Throughput|L1/TEX Hit|L2 Hit|thread_inst_executed_per|threads_uniform|inst_executed.sum|Local" "$R/ncu-$name.txt" | head -40
  pack
}
case "${1:-1}" in
  1) breakdown flow-0.6-direct 0.6
     breakdown flow-0.6-gather48 0.6 48
     breakdown flow-0-gather48 0 48
     breakdown flow-0.6-direct-again 0.6 ;;
  2) profile start-direct 0
     profile flow-direct 0.6
     profile flow-gather48 0.6 48 ;;
  3) breakdown flow-0.6-direct 0.6
     breakdown flow-0.6-gather16 0.6 16
     breakdown flow-0.6-gather16-fluid 0.6 16 False
     breakdown flow-0.6-gather24 0.6 24
     breakdown flow-0.6-direct-again 0.6 ;;
  5) breakdown flow-0.6-direct 0.6
     breakdown flow-0.6-shared16 0.6 16 True True
     breakdown flow-0.6-shared16-fluid 0.6 16 False True
     breakdown flow-0.6-direct-again 0.6
     breakdown flow-0-shared16 0 16 True True ;;
  4) breakdown flow-0-gather16 0 16
     profile flow-gather16 0.6 16 ;;
esac
ls "$R"
