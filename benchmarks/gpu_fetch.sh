#!/usr/bin/env bash
# Issue 17: the neighbours' values read without Warp's general indexing (simulator/sph/fetch.py) against the commit
# before it (.gpu/head: `git archive 88e8736`, staged as gpu_stage.sh stages its trees), same call, same card.
#   bash benchmarks/gpu_fetch.sh 1   one step by kernel at 65k and 1M: this tree, the one before, this tree again;
#                                    Nsight Compute on the acceleration pass (~4 min)
#   bash benchmarks/gpu_fetch.sh 2   validate.py (the accuracy), scaling.py at 65k, 1M and 100M on this card (~4 min)
#   bash benchmarks/gpu_fetch.sh 3   Lobovský at 0.0025 with wall_friction 0.02 (issue 15, ~2 min)
# Staging: carry [".gpu/a", ".gpu/head"]: mkdir -p ~/gpu-stage && cp .gpu/a/part00 ~/gpu-stage/ && cp -rL .gpu/head ~/gpu-stage/
# and at once carry [".gpu/b"]: bash benchmarks/gpu_fetch.sh 1
source benchmarks/gpu_common.sh
HEAD_TREE=~/gpu-stage/head
ln -sfn "$PWD/tests" "$HEAD_TREE/tests"   # validate.py reads its curves from tests/data
breakdown() {  # name, options...
  local name=$1; shift
  timeout 150 python benchmarks/step_breakdown.py --device cuda --steps 100 "$@" --out "$R/step-breakdown-$name.json" \
    2>&1 | quiet | tee "$R/step-breakdown-$name.txt" | grep -A3 "particles,"
  pack
}
case "${1:-1}" in
  1) breakdown fetch
     (cd "$HEAD_TREE" && breakdown before-fetch)
     breakdown fetch-again
     timeout 200 ncu --kernel-name regex:acceleration --launch-skip 30 --launch-count 1 --section SpeedOfLight \
       --section Occupancy --section LaunchStats --section WarpStateStats --section ComputeWorkloadAnalysis \
       --section InstructionStats python benchmarks/step_breakdown.py --device cuda --sizes 16 --steps 5 \
       --out "$R/ncu-fetch.json" > "$R/ncu-fetch.txt" 2>&1
     grep -E "Duration|Registers Per|Achieved Occupancy|Compute \(SM\)|Issued Ipc|Executed Instructions  |highest-utilized" \
       "$R/ncu-fetch.txt" | head -10
     pack ;;
  2) timeout 150 python benchmarks/validate.py --device cuda --spacings 0.01,0.005 --tank-spacing 0.01 --tank-end 1 \
       --out "$R/validate-fetch.json" 2>&1 | quiet | tail -4
     pack
     ( while sleep 20; do pack; done ) &   # a call cut short still brings back the sizes done
     timeout 360 python benchmarks/scaling.py --device cuda --sizes 1,16,1526 --out "$R/scaling-cuda-h100.json" \
       --chart "$R/scaling-h100.png" 2>&1 | quiet | tail -8
     kill %1 2>/dev/null
     pack ;;
  3) timeout 300 python benchmarks/lobovsky.py --device cuda --spacings 0.0025 --wall-friction 0.02 \
       --out "$R/lobovsky-cuda-h100-0.0025-w0.02.json" --chart "$R/lobovsky-cuda-h100-0.0025-w0.02.png" 2>&1 | quiet | tail -4
     pack ;;
esac
ls "$R"
