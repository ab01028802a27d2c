#!/usr/bin/env bash
# Makes the ignored .gpu/ staging the gpu_*.sh scripts need, here, from the project root (minutes the first time):
# Warp in two pieces (.gpu/a, .gpu/b: ../shared/gpu/make-parts, which empties .gpu first), and the trees the
# GPU scripts time beside this one, each without its scenes and tests (links to this checkout's: the 64 MiB a call carries):
#   .gpu/old    ab08b2c, the hand-written neighbour walks (issue 17's "before")
#   .gpu/pre20  ed85159, the layout before issue 20 (its speed must not move)
#   .gpu/exact  b63bd02, IEEE division and square root in the pair interactions (before simulator/sph/approx.py)
# Then, on the device (two calls, the second at once after the first: the machine waits 30 s):
#   carry [".gpu/a", ".gpu/old", ".gpu/pre20"]:  mkdir -p ~/gpu-stage && cp .gpu/a/part00 ~/gpu-stage/ && cp -rL .gpu/old .gpu/pre20 ~/gpu-stage/
#   carry [".gpu/b"]:                            bash benchmarks/gpu_first.sh     (or gpu_walks.sh, gpu_scaling.sh, ...)
set -eu
../shared/gpu/make-parts pytest pluggy iniconfig networkx
for tree in old:ab08b2c pre20:ed85159 exact:b63bd02; do
  name=${tree%%:*}
  rm -rf ".gpu/$name" && mkdir -p ".gpu/$name"
  commit=${tree##*:}
  git archive "$commit" simulator voxelizer cli benchmarks $(git ls-tree --name-only "$commit" foundation) \
    | tar x -C ".gpu/$name"
  rm -rf ".gpu/$name/benchmarks/results" ".gpu/$name/benchmarks/charts"
  ln -s ../../scenes ".gpu/$name/scenes"
  ln -s ../../tests ".gpu/$name/tests"   # validate.py reads its curves from tests/data
done
du -sh .gpu/*
