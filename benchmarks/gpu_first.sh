#!/usr/bin/env bash
# The first GPU call of a session, most needed first (a call cut short keeps what came before; ~9 min on an H100):
# issue 17's per-kernel breakdown (this tree), this tree beside Warp's example, issue 19's emitter cost, then the
# breakdown of ab08b2c's hand-written walks (same card, same call). gpu_walks.sh then gpu_scaling.sh carry on.
# Staging as in gpu_walks.sh's header; then, carry [".gpu/b", ".gpu/old"]:   bash benchmarks/gpu_first.sh
source benchmarks/gpu_common.sh
OLD=$PWD/.gpu/old
cp benchmarks/step_breakdown.py benchmarks/simulate_bench.py benchmarks/common.py "$OLD/benchmarks/"
timeout 170 python benchmarks/step_breakdown.py --device cuda --out "$R/step-breakdown-new.json" 2>&1 | quiet | tee "$R/step-breakdown-new.txt" | tail -40
pack
timeout 120 python benchmarks/simulate_bench.py --device cuda --example .gpu/b/example_sph.py \
  --out "$R/simulate-bench-new.json" 2>&1 | quiet | tail -10
pack
timeout 130 python benchmarks/emitter_cost.py --device cuda --out "$R/emitter-cost-cuda.json" 2>&1 | quiet | tail -6
pack
(cd "$OLD" && timeout 150 python benchmarks/step_breakdown.py --device cuda --out "$R/step-breakdown-old.json" 2>&1 | quiet | tee "$R/step-breakdown-old.txt" | tail -12)
pack
ls "$R"
