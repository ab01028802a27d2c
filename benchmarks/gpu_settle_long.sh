#!/usr/bin/env bash
# Issue 15: how long settling must be where 5.5 √(H/g) was not enough (gpu_settle.sh): the rocker arm at 0.0025 and
# the box tank at rest at 0.005, 1 s after settling for ~10 and ~18 √(H/g) (~3 min). Staging as gpu_settle.sh's.
source benchmarks/gpu_common.sh
export PYTHONPATH=~/gpu-site:$PWD
for t in 1.1 2.0; do
  timeout 150 python benchmarks/start_blast.py --device cuda --scenes benchmarks/scenes/rocker_tank.toml \
    --set scene.particle_spacing=0.0025 --set time.end=1.0 --set time.output_rate=100 --set time.settle=$t \
    --out "$R/start-blast-rocker-0.0025-settle-$t.json" 2>&1 | quiet | tail -2
  pack
done
for t in 1.75 3.2; do
  timeout 150 python benchmarks/start_blast.py --device cuda --scenes scenes/tank_at_rest.toml \
    --set scene.particle_spacing=0.005 --set time.end=1.0 --set time.output_rate=100 --set time.settle=$t \
    --out "$R/start-blast-tank-0.005-settle-$t.json" 2>&1 | quiet | tail -2
  pack
done
ls "$R"
