#!/usr/bin/env bash
# Issue 17: the step in the flow, not only at the start. dragon_box's column falls freely for its first 0.3 s,
# touching no wall, and every step figure so far was timed there; here the same breakdown after 0.6 s (the water
# on the dragon and the floor) and 1.2 s, at 65,536 and 1,030,400 particles, and Lobovský at 0.0025 after 0.3 s
# (the surge along the floor) and 0.6 s (against the far wall). ~3 min.
# Staging: carry [".gpu/a"]: mkdir -p ~/gpu-stage && cp .gpu/a/part00 ~/gpu-stage/; then carry [".gpu/b"]:
# bash benchmarks/gpu_flow_step.sh
source benchmarks/gpu_common.sh
export PYTHONPATH=~/gpu-site:$PWD
for after in 0 0.6 1.2; do
  timeout 150 python benchmarks/step_breakdown.py --device cuda --steps 100 --sizes 1,16 --after $after \
    --out "$R/step-breakdown-flow-$after.json" 2>&1 | quiet | grep "particles after\|acceleration\|density_rate\|wall_density"
  pack
done
for after in 0 0.3 0.6; do
  timeout 100 python benchmarks/step_breakdown.py --device cuda --steps 100 --scene scenes/lobovsky_dam_break.toml \
    --set scene.particle_spacing=0.0025 --set scene.voxel_size=0.0025 --after $after \
    --out "$R/step-breakdown-lobovsky-flow-$after.json" 2>&1 | quiet | grep "particles after\|acceleration\|density_rate\|wall_density"
  pack
done
ls "$R"
