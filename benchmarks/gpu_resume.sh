#!/usr/bin/env bash
# Issue 16's resume on the GPU, and issue 15 / 17 numbers while the card is here, as one device call, most needed
# first (a call cut short keeps what came before). Staging as in gpu_issue15_rest.sh; ~5 min on an H100.
# Everything lands in $OUT/results.tgz (a call brings back at most 8 files): tar xzf it into a folder of your own.
set -u
[ -d ~/gpu-site/warp ] || bash .gpu/b/install.sh >/dev/null 2>&1
export PYTHONPATH=~/gpu-site:$PWD
R=$(mktemp -d)
pack() { tar czf "$OUT/results.tgz" -C "$R" .; }
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader | tee "$R/card.txt"
# how far a resumed run lands from an uninterrupted one, against the card's own run-to-run spread
timeout 200 python benchmarks/resume_check.py --device cuda --out "$R/resume-cuda.json" 2>&1 | grep -v -i warn | tail -4
pack
# the CUDA-only tests after the solver's state changes (graphs, CPU/CUDA agreement)
timeout 200 python -m pytest -q -p no:cacheprovider tests/test_simulate.py tests/test_probes.py -k cuda 2>&1 | tail -3 \
  | tee "$R/cuda-tests.txt"
# issue 17's first number: one step by kernel at 65k and 1M particles
timeout 240 python benchmarks/step_breakdown.py --device cuda --out "$R/step-breakdown-cuda.json" 2>&1 \
  | grep -v -i warn | tail -30
pack
# issue 19's cost target: an emitting run at ~1M live particles against the same run without (within 10%)
timeout 150 python benchmarks/emitter_cost.py --device cuda --out "$R/emitter-cost-cuda.json" 2>&1 \
  | grep -v -i warn | tail -5
pack
# issue 15: the walls' friction against the slow surge front: the dam break (front RMS; tank at rest at 0.02 for
# 1 s) and Lobovský's impact at 0.005, α_wall = 0 … 0.1 (0.05 = the default)
for wf in 0 0.0125 0.025 0.05 0.1; do
  timeout 60 python benchmarks/validate.py --device cuda --spacings 0.005 --tank-spacing 0.02 --tank-end 1 \
    --wall-friction $wf --out "$R/validate-cuda-wall$wf.json" 2>&1 | grep -v -i warn | tail -2
  timeout 60 python benchmarks/lobovsky.py --device cuda --spacings 0.005 --wall-friction $wf \
    --out "$R/lobovsky-cuda-wall$wf.json" --chart "$R/lobovsky-wall$wf.png" 2>&1 | grep -v -i warn | tail -4
  pack
done
# issue 15's remedies chart points again, the kernels compiled before the first variant is timed
timeout 150 python benchmarks/tradeoffs.py --device cuda --what remedies --spacing 0.005 \
  --out "$R/remedies-cuda.json" 2>&1 | grep -v -i warn | tail -6
pack
ls "$R"
