#!/usr/bin/env bash
# One case of a sweep per Slurm array task, no Dask: each task runs `simulate batch SWEEP --case $SLURM_ARRAY_TASK_ID`.
#
#   n=$(simulate batch SWEEP.toml --list --json | python3 -c 'import json,sys; print(len(json.load(sys.stdin)["cases"]))')
#   job=$(sbatch --parsable --array=0-$((n - 1)) batch/slurm-array.sh SWEEP.toml [OUTPUT])
#   sbatch --dependency=afterany:$job batch/slurm-array.sh SWEEP.toml [OUTPUT]   # no array: summary + leftovers
#
# The last line (no SLURM_ARRAY_TASK_ID) runs the whole sweep on its node: every case the array finished is
# skipped, one a task lost to a time limit or node failure is run, and summary.csv/json are rewritten from all
# the cases' markers. Run from the checkout, with voxsph installed in the environment the job inherits.
#SBATCH --job-name=voxsph-case
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=4
#SBATCH --gpus=1
#SBATCH --time=01:00:00
#SBATCH --output=slurm-%x-%A_%a.out
set -euo pipefail
if [ $# -lt 1 ]; then
    echo "usage: sbatch --array=0-N batch/slurm-array.sh SWEEP.toml [OUTPUT]" >&2
    exit 2
fi
sweep=$1
output=(${2:+-o "$2"})
# one voxel cache for every task: its per-scene lock voxelizes each static scene once (needs flock on the
# shared file system: NFSv4, or Lustre mounted with -o flock)
export VOXSPH_CACHE=${VOXSPH_CACHE:-${SLURM_SUBMIT_DIR:-$PWD}/.voxsph-cache}
if [ -n "${SLURM_ARRAY_TASK_ID:-}" ]; then
    exec simulate batch "$sweep" "${output[@]}" --case "$SLURM_ARRAY_TASK_ID"
fi
exec simulate batch "$sweep" "${output[@]}"
