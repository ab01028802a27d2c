#!/usr/bin/env bash
# A sweep on a Dask cluster that lives for one Slurm job: a scheduler on the job's first node, one Dask worker
# per GPU on every node (each pinned to its card with CUDA_VISIBLE_DEVICES; one per core on CPU-only nodes),
# and `simulate batch --scheduler` handing them the cases.
#
#   sbatch --nodes=2 --gpus-per-node=4 batch/slurm-dask.sh SWEEP.toml [OUTPUT]
#
# Interrupted (time limit, scancel)? Submit it again: finished cases are skipped, interrupted ones rerun.
# Run from the checkout, with voxsph installed in the environment the job inherits.
#SBATCH --job-name=voxsph-sweep
#SBATCH --nodes=1
#SBATCH --ntasks-per-node=1
#SBATCH --gpus-per-node=1
#SBATCH --cpus-per-task=8
#SBATCH --time=04:00:00
#SBATCH --output=slurm-%x-%j.out
set -euo pipefail
if [ $# -lt 1 ]; then
    echo "usage: sbatch batch/slurm-dask.sh SWEEP.toml [OUTPUT]" >&2
    exit 2
fi
sweep=$1
output=(${2:+-o "$2"})
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
work=${SLURM_SUBMIT_DIR:-$PWD}/.dask-${SLURM_JOB_ID:-$$}
scheduler_file=$work/scheduler.json
mkdir -p "$work"
export VOXSPH_CACHE=${VOXSPH_CACHE:-${SLURM_SUBMIT_DIR:-$PWD}/.voxsph-cache}

dask scheduler --scheduler-file "$scheduler_file" --no-dashboard > "$work/scheduler.log" 2>&1 &
scheduler=$!
trap 'kill $scheduler ${workers:-} 2>/dev/null || true' EXIT
for _ in $(seq 120); do [ -s "$scheduler_file" ] && break; sleep 1; done
[ -s "$scheduler_file" ] || { echo "the Dask scheduler did not start: $work/scheduler.log" >&2; exit 2; }

# one task per node starts that node's workers
srun --ntasks="${SLURM_NNODES:-1}" --ntasks-per-node=1 bash "$here/node-workers.sh" "$scheduler_file" \
    > "$work/workers.log" 2>&1 &
workers=$!
simulate batch "$sweep" "${output[@]}" --scheduler "$scheduler_file"
