#!/usr/bin/env bash
# Issue 15: does Lobovský's impact time converge to the experiment with resolution? The dam break at 0.00125
# (13.8M particles) to t √(g/H) = 5.6 (past the plateau window), defaults, frames at 10/s. It takes more than one
# device call, so the run file stays on the machine (~/lob) and each call resumes it (`simulate scene --resume`)
# for at most $BUDGET seconds (default 420), then scores it once it has reached its end.
#   bash benchmarks/gpu_lobovsky_fine.sh breakdown   # first: the scene's step by kernel at 0.005, 0.0025, 0.00125
#   bash benchmarks/gpu_lobovsky_fine.sh             # then, call after call while the machine is warm
# Staging: carry [".gpu/a"]: mkdir -p ~/gpu-stage && cp .gpu/a/part00 ~/gpu-stage/; then carry [".gpu/b"].
source benchmarks/gpu_common.sh
export PYTHONPATH=~/gpu-site:$PWD
SCENE=scenes/lobovsky_dam_break.toml
if [ "${1:-}" = breakdown ]; then
  for s in 0.005 0.0025 0.00125; do
    python benchmarks/step_breakdown.py --device cuda --scene $SCENE --set scene.particle_spacing=$s \
      --set scene.voxel_size=$s --steps 40 --out "$R/step-breakdown-cuda-lobovsky-$s.json" 2>&1 | quiet | head -14
  done
  shift
fi
mkdir -p ~/lob
F=~/lob/lobovsky_0.00125.h5
RESUME=""; [ -f $F ] && RESUME=--resume
start=$(date +%s)
timeout ${BUDGET:-420} python -c "from cli.simulate import main; main()" scene $SCENE \
  --set scene.particle_spacing=0.00125 --set scene.voxel_size=0.00125 --set time.output_rate=10 \
  --end-time 0.98 -o $F $RESUME --json > "$R/fine-summary.json" 2> "$R/fine-stderr.txt"
rc=$?
echo "simulate rc=$rc after $(( $(date +%s) - start )) s ($RESUME)"; tail -3 "$R/fine-stderr.txt" | cut -c1-300
python - <<PY
import h5py
with h5py.File("$F", "r") as f:
    t = f["particles/fluid/position/time"][:]
    print("frames", len(t), "last t", t[-1] if len(t) else None, "particles", f["particles/fluid/position/value"].shape[1])
PY
if [ $rc = 0 ]; then
  python benchmarks/lobovsky.py --run $F --out "$R/lobovsky-cuda-0.00125.json" --chart "$R/lobovsky-cuda-0.00125.png" \
    2>&1 | quiet | tail -12
fi
pack
ls "$R"
