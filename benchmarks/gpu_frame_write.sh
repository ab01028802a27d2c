#!/usr/bin/env bash
# What writing frames costs a run on the device's 16 cores: frame_write.py at 1.7M and 13.8M particles, then the
# Lobovský run at 0.0025 (1,728,000 particles, 25 frames) end to end with the chunks deflated on every core,
# with HDF5's own filters (the writer before simulator/output/chunks.py), and with the pool again.
# Staging: carry [".gpu/a"]: mkdir -p ~/gpu-stage && cp .gpu/a/part00 ~/gpu-stage/; then carry [".gpu/b"]:
# bash benchmarks/gpu_frame_write.sh
source benchmarks/gpu_common.sh
export PYTHONPATH=~/gpu-site:$PWD
python benchmarks/frame_write.py --sizes 1.728,13.824 --out "$R/frame-write-h100-host.json" 2>&1 | quiet
for variant in pool hdf5 pool2; do
  python - <<PY 2>&1 | quiet | grep -v "^s=" | tail -3
import sys, time
sys.path.insert(0, "benchmarks")
if "$variant" == "hdf5":
    from simulator.output import chunks
    chunks.PARTICLES_PER_CHUNK, chunks._direct = 1 << 62, (lambda dataset: False)
sys.argv = ["lobovsky.py", "--device", "cuda", "--spacings", "0.0025", "--out", "$R/lobovsky-0.0025-$variant.json",
            "--chart", "$R/lobovsky-0.0025-$variant.png"]
import lobovsky
start = time.perf_counter()
lobovsky.main()
print("$variant: the whole run and its scoring", round(time.perf_counter() - start, 1), "s")
PY
  python -c "import json; r = json.load(open('$R/lobovsky-0.0025-$variant.json'))['rows'][0]; print('$variant', 'run wall_s', round(r['wall_s'], 1), 'steps', r['steps'])"
done
pack
ls "$R"
