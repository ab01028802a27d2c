#!/usr/bin/env bash
# Issue 17: the pair interactions' divisions and square roots approximate on the GPU (simulator/sph/approx.py,
# wp.div_approx) against b63bd02's exact ones (.gpu/exact, benchmarks/gpu_stage.sh), same call, same card.
#   bash benchmarks/gpu_approx.sh 1   one step by kernel at 65k and 1M particles: approx, exact, exact with fast
#                                     math (the bound), approx with 64 registers; Nsight Compute on approx (~5 min)
#   bash benchmarks/gpu_approx.sh 2   the accuracy they were bought at (validate.py: dam break front and density
#                                     error, the tank's hydrostatic error) in both trees; simulate_bench beside Warp's
#                                     example; emitter_cost (~6 min)
#   bash benchmarks/gpu_approx.sh 3   Lobovský et al. 2014 at 0.0025 (1.7M particles; issue 15's last open case, ~8 min)
# Staging: carry [".gpu/a", ".gpu/exact"]: mkdir -p ~/gpu-stage && cp .gpu/a/part00 ~/gpu-stage/ && cp -rL .gpu/exact ~/gpu-stage/
# and at once carry [".gpu/b"]: bash benchmarks/gpu_approx.sh 1
source benchmarks/gpu_common.sh
EXACT=~/gpu-stage/exact
ln -sfn "$PWD/tests" "$EXACT/tests"   # validate.py reads its curves from tests/data
[ -e .gpu/b/example_sph.py ] && cp .gpu/b/example_sph.py ~/gpu-stage/   # later calls carry no .gpu/b
cp benchmarks/step_breakdown.py benchmarks/common.py benchmarks/simulate_bench.py "$EXACT/benchmarks/"
breakdown() {  # name, options...
  local name=$1; shift
  timeout 150 python benchmarks/step_breakdown.py --device cuda --steps 100 "$@" --out "$R/step-breakdown-$name.json" \
    2>&1 | quiet | tee "$R/step-breakdown-$name.txt" | grep -A3 "particles,"
  pack
}
profile() {  # name, options...
  local name=$1; shift
  timeout 200 ncu --kernel-name regex:acceleration --launch-skip 30 --launch-count 1 --section SpeedOfLight \
    --section Occupancy --section LaunchStats --section WarpStateStats --section ComputeWorkloadAnalysis \
    --section InstructionStats python benchmarks/step_breakdown.py --device cuda --sizes 16 --steps 5 "$@" \
    --out "$R/ncu-$name.json" > "$R/ncu-$name.txt" 2>&1
  grep -E "Duration|Registers Per|Achieved Occupancy|Theoretical Occupancy|Compute \(SM\)|Issued Ipc|Executed Instructions  " \
    "$R/ncu-$name.txt" | head -12
  pack
}
validate() {  # name
  timeout 200 python benchmarks/validate.py --device cuda --spacings 0.01,0.005 --tank-spacing 0.01 --tank-end 1 \
    --out "$R/validate-$1.json" 2>&1 | quiet | tail -8
  pack
}
case "${1:-1}" in
  1) breakdown approx
     (cd "$EXACT" && breakdown exact)
     (cd "$EXACT" && breakdown exact-fast-math --fast-math)
     breakdown approx-regs64 --max-registers 64
     profile approx ;;
  2) validate approx
     (cd "$EXACT" && validate exact)
     timeout 100 python benchmarks/simulate_bench.py --device cuda --example ~/gpu-stage/example_sph.py \
       --out "$R/simulate-bench-approx.json" 2>&1 | quiet | tail -10
     timeout 60 python benchmarks/emitter_cost.py --device cuda --out "$R/emitter-cost-cuda.json" 2>&1 | quiet | tail -7
     pack ;;
  3) timeout 560 python benchmarks/lobovsky.py --device cuda --spacings 0.0025 --out "$R/lobovsky-cuda-0.0025.json" \
       --chart "$R/lobovsky-cuda-0.0025.png" 2>&1 | quiet | tail -12
     pack ;;
esac
ls "$R"
