#!/usr/bin/env bash
# Issue 15: still water's settling before t = 0 (simulator/pipeline/settle.py), same call, same card: the mesh tanks
# and the box tank at rest at 0.005 (and the rocker arm at 0.0025), 1 s, settled ("auto", the default) and not
# (settle = 0, the code before); then validate.py at the defaults (the dam break is not settled: unchanged) with the
# tank settled and not (~5 min).
# Staging: carry [".gpu/a"]: mkdir -p ~/gpu-stage && cp .gpu/a/part00 ~/gpu-stage/; then carry [".gpu/b"]:
# bash benchmarks/gpu_settle.sh
source benchmarks/gpu_common.sh
export PYTHONPATH=~/gpu-site:$PWD
TANKS=benchmarks/scenes/armadillo_tank.toml,benchmarks/scenes/rocker_tank.toml,scenes/tank_at_rest.toml
for settle in auto 0; do
  extra=(); [ "$settle" = auto ] || extra=(--set "time.settle=$settle")
  timeout 240 python benchmarks/start_blast.py --device cuda --scenes "$TANKS" --set scene.particle_spacing=0.005 \
    --set time.end=1.0 --set time.output_rate=100 "${extra[@]}" --out "$R/start-blast-tanks-0.005-settle-$settle.json" \
    2>&1 | quiet | tail -4
  pack
  timeout 120 python benchmarks/start_blast.py --device cuda --scenes benchmarks/scenes/rocker_tank.toml \
    --set scene.particle_spacing=0.0025 --set time.end=1.0 --set time.output_rate=100 "${extra[@]}" \
    --out "$R/start-blast-rocker-0.0025-settle-$settle.json" 2>&1 | quiet | tail -2
  pack
done
timeout 150 python benchmarks/validate.py --device cuda --spacings 0.005 --tank-spacing 0.005 --tank-end 2 \
  --out "$R/validate-settle-auto.json" 2>&1 | quiet | tail -3
pack
timeout 60 python benchmarks/validate.py --device cuda --spacings "" --tank-spacing 0.005 --tank-end 2 --settle 0 \
  --out "$R/validate-settle-0.json" 2>&1 | quiet | tail -2
pack
ls "$R"
