#!/usr/bin/env bash
# Start this node's Dask workers for the scheduler in $1 (batch/slurm-dask.sh runs it once per node):
# one single-threaded worker per GPU, each seeing only its card, or one per core where there is no GPU.
set -euo pipefail
scheduler_file=$1
node=$(hostname -s)
# the cards Slurm gave this job (CUDA_VISIBLE_DEVICES), else every card nvidia-smi lists
cards=${CUDA_VISIBLE_DEVICES-$(nvidia-smi --query-gpu=index --format=csv,noheader 2>/dev/null | paste -sd, -)}
# --death-timeout: the workers end once the scheduler is gone (the sweep done, the job ended)
common=(--scheduler-file "$scheduler_file" --nthreads 1 --memory-limit 0 --no-dashboard --death-timeout 60)
if [ -n "$cards" ]; then
    IFS=, read -ra ids <<< "$cards"
    for card in "${ids[@]}"; do
        CUDA_VISIBLE_DEVICES=$card dask worker "${common[@]}" --name "$node-gpu$card" &
    done
else
    CUDA_VISIBLE_DEVICES= dask worker "${common[@]}" --nworkers "${SLURM_CPUS_ON_NODE:-$(nproc)}" --name "$node-cpu" &
fi
wait
