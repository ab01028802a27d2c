#!/usr/bin/env bash
# Issue 15, finer than the CPU reaches (~5 min): (1) Lobovský at 0.0025 kept, frames at 50/s, then the water's
# profile at the far wall over the plateau window (wall_profile.py: is S3's low at 30 mm there, and what carries
# it); (2) dragons_dam_break's risen particles at 0.025 and 0.0175 (runup.py: runup or impact jet, as the
# resolution grows; 0.1 / 0.05 / 0.035 are the CPU's, benchmarks/README.md "What rises in dragons_dam_break").
# Staging: carry [".gpu/a"]: mkdir -p ~/gpu-stage && cp .gpu/a/part00 ~/gpu-stage/; then carry [".gpu/b"]:
# bash benchmarks/gpu_issue15_fine.sh
source benchmarks/gpu_common.sh
export PYTHONPATH=~/gpu-site:$PWD
K=$(mktemp -d)
timeout 300 python benchmarks/lobovsky.py --device cuda --spacings 0.0025 --output-rate 50 --keep "$K" \
  --out "$R/lobovsky-0.0025-kept.json" --chart "$R/lobovsky-0.0025-kept.png" 2>&1 | quiet | tail -8
ls -la "$K"
for run in "$K"/*.h5; do
  timeout 120 python benchmarks/wall_profile.py "$run" --out "$R/wall-profile-0.0025.json" 2>&1 | quiet | tail -25
done
rm -rf "$K"
pack
for s in 0.025 0.0175; do
  timeout 150 python benchmarks/runup.py --device cuda --scene scenes/dragons_dam_break.toml --set time.end=1.2 \
    --set time.output_rate=100 --set scene.particle_spacing=$s --set scene.voxel_size=$s \
    --out "$R/runup-dragons_dam_break-cuda-$s.json" 2>&1 | quiet | tail -8
  pack
done
ls "$R"
