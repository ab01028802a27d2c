#!/usr/bin/env bash
# Issue 17: what the wall samples' cells of h (walks.WALL_REACH = 1, chosen at the start's free fall, where no
# particle walks them) cost in the flow: dragon_box after 0.6 s and Lobovský at 0.0025 after 0.3 s, with cells of
# h and of h / 2 (with_constant.py ...WALL_REACH=2), same call, 1 / 2 / 1 / 2. ~3 min.
# Staging: carry [".gpu/a"]: mkdir -p ~/gpu-stage && cp .gpu/a/part00 ~/gpu-stage/; then carry [".gpu/b"]:
# bash benchmarks/gpu_wall_reach.sh
source benchmarks/gpu_common.sh
export PYTHONPATH=~/gpu-site:$PWD
for reach in 1 2 1 2; do
  timeout 100 python benchmarks/with_constant.py simulator.sph.walks.WALL_REACH=$reach benchmarks/step_breakdown.py --device cuda --steps 100 \
    --sizes 1,16 --after 0.6 --out "$R/step-breakdown-flow-0.6-reach$reach-$SECONDS.json" 2>&1 | quiet \
    | grep "particles after\|acceleration\|density_rate"
  pack
done
for reach in 1 2; do
  timeout 80 python benchmarks/with_constant.py simulator.sph.walks.WALL_REACH=$reach benchmarks/step_breakdown.py --device cuda --steps 100 \
    --scene scenes/lobovsky_dam_break.toml --set scene.particle_spacing=0.0025 --set scene.voxel_size=0.0025 \
    --after 0.3 --out "$R/step-breakdown-lobovsky-flow-0.3-reach$reach.json" 2>&1 | quiet \
    | grep "particles after\|acceleration\|density_rate"
  pack
done
ls "$R"
