#!/usr/bin/env bash
# Issue 17: this tree (generated, clipped walks, fused passes, smaller cell tables: 45567ff …) against ab08b2c (hand-written walks),
# same card, same call, measured by the same scripts; then the leftovers of issues 16 and 15 (gpu_resume.sh's list).
#
# Staging: benchmarks/gpu_stage.sh's header (the last call: carry [".gpu/b"], bash benchmarks/gpu_walks.sh).
# Everything lands in $OUT/results.tgz (a call brings back at most 8 files), most needed first.
source benchmarks/gpu_common.sh
OLD=~/gpu-stage/old
cp benchmarks/step_breakdown.py benchmarks/simulate_bench.py benchmarks/common.py "$OLD/benchmarks/"  # same scripts
# 1. one step by kernel, hand-written walks then generated ones, 65k and 1M (h = 2 spacings)
# (this tree first: a call cut short by the device budget still brings back its numbers)
timeout 170 python benchmarks/step_breakdown.py --device cuda --out "$R/step-breakdown-new.json" 2>&1 | quiet
pack
(cd "$OLD" && timeout 170 python benchmarks/step_breakdown.py --device cuda --out "$R/step-breakdown-old.json" 2>&1 | quiet)
pack
[ "${1:-}" = quick ] && { ls "$R"; exit 0; }   # `bash benchmarks/gpu_walks.sh quick`: the breakdowns only (~4 min)
# 2. support 4 spacings at 1M (both), 5M at the defaults (new)
timeout 90 python benchmarks/step_breakdown.py --device cuda --sizes 16 --smoothing-ratio 4 --steps 30 \
  --out "$R/step-breakdown-new-h4.json" 2>&1 | quiet | head -8
(cd "$OLD" && timeout 90 python benchmarks/step_breakdown.py --device cuda --sizes 16 --smoothing-ratio 4 --steps 30 \
  --out "$R/step-breakdown-old-h4.json" 2>&1 | quiet | head -3)
timeout 90 python benchmarks/step_breakdown.py --device cuda --sizes 76.3 --steps 50 \
  --out "$R/step-breakdown-new-5m.json" 2>&1 | quiet | head -8
pack
# 3. the accuracy the speed is bought at (dam break at 0.005, tank at rest 0.02 for 1 s), generated walks
timeout 80 python benchmarks/validate.py --device cuda --spacings 0.005 --tank-spacing 0.02 --tank-end 1 \
  --out "$R/validate-cuda-walks.json" 2>&1 | quiet | tail -3
pack
# 4. issue 16: a resumed run against an uninterrupted one, beside the card's run-to-run spread; CUDA-only tests
timeout 90 python benchmarks/resume_check.py --device cuda --out "$R/resume-cuda.json" 2>&1 | quiet | tail -4
timeout 120 python -m pytest -q -p no:cacheprovider tests/test_simulate.py tests/test_probes.py -k cuda 2>&1 | tail -3 \
  | tee "$R/cuda-tests.txt"
pack
# 5. beside Warp's example (its spacing = h: compare pairs too)
timeout 100 python benchmarks/simulate_bench.py --device cuda --example .gpu/b/example_sph.py \
  --out "$R/simulate-bench-walks.json" 2>&1 | quiet | tail -8
pack
ls "$R"
