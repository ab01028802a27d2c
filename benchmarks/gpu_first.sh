#!/usr/bin/env bash
# The first GPU call of a session, most needed first (a call cut short keeps what came before; ~9.5 min on an H100):
# this tree beside Warp's example and beside the layout before issue 20 (its speed check), issue 19's emitter
# cost, then issue 17's per-kernel breakdown of this tree and of ab08b2c's hand-written walks (same card, same call).
# gpu_walks.sh then gpu_scaling.sh carry on.
# Staging: benchmarks/gpu_stage.sh's header (the last call: carry [".gpu/b"], bash benchmarks/gpu_first.sh).
source benchmarks/gpu_common.sh
OLD=~/gpu-stage/old PRE=~/gpu-stage/pre20
for tree in "$OLD" "$PRE"; do cp benchmarks/step_breakdown.py benchmarks/simulate_bench.py benchmarks/common.py "$tree/benchmarks/"; done
timeout 100 python benchmarks/simulate_bench.py --device cuda --example .gpu/b/example_sph.py \
  --out "$R/simulate-bench-new.json" 2>&1 | quiet | tail -10
pack
# issue 20: the layout before it, the same benchmark, same card (its speed must not move)
(cd "$PRE" && timeout 80 python benchmarks/simulate_bench.py --device cuda --out "$R/simulate-bench-pre20.json" 2>&1 | quiet | tail -6)
pack
# issue 19: an emitting run (nozzle, nozzle + sink, inlet) against none at ~1M live particles
timeout 120 python benchmarks/emitter_cost.py --device cuda --out "$R/emitter-cost-cuda.json" 2>&1 | quiet | tail -7
pack
[ "${1:-}" = quick ] && { ls "$R"; exit 0; }   # `bash benchmarks/gpu_first.sh quick`: the three above only (~5 min)
timeout 150 python benchmarks/step_breakdown.py --device cuda --out "$R/step-breakdown-new.json" 2>&1 | quiet | tee "$R/step-breakdown-new.txt" | tail -40
pack
(cd "$OLD" && timeout 140 python benchmarks/step_breakdown.py --device cuda --out "$R/step-breakdown-old.json" 2>&1 | quiet | tee "$R/step-breakdown-old.txt" | tail -12)
pack
ls "$R"
