#!/bin/bash
# A parameter sweep spread over a Slurm cluster with a job array: one array task per shard,
# each running `amb-hil sweep --shard K/N` on the cores Slurm gives it, and a dependent job
# that merges the shard outputs. No scheduler code of ours: the shard index is
# SLURM_ARRAY_TASK_ID.
#
# Submit from a clone of the repository on a file system that the compute nodes share, with
# `amb-hil` on PATH (the paths below are relative to the repository root, where the script
# changes to):
#
#   hil/slurm-sweep.sh
#
# It makes sweeps/damping/, submits itself as the array (logs sweeps/damping/slurm-A_K.out)
# and the merge (sweeps/damping/merge-J.out), which runs once every array task has COMPLETED
# (afterok; it is cancelled if one fails), and prints "array job A, merge job J". The result
# is sweeps/damping/merged/sweep.csv; its `outcome` column says what each variant did (ok,
# touchdown, non-finite, stopped, not-run). Slurm opens a job's --output file before the job
# starts, so that folder has to exist when the job is submitted: hence the script submits
# itself rather than being given to sbatch. (`sbatch hil/slurm-sweep.sh` from the repository
# root works too, logging to ./slurm-A_K.out, but then the merge is yours to submit.)
#
#   hil/slurm-sweep.sh --local
#
# runs the same sweep whole on this machine into sweeps/damping/whole, without Slurm: the
# merged table equals it bit for bit, timings aside (hil/slurm-test checks that).
#
# The sweep: 4 inner-damping decrements x 3 amplifier dead zones = 12 variants of the
# 0.1 Hz/s run-up, 4 shards of 3 variants, 2 worker threads per task. Variant i runs in
# shard (i mod 4) + 1; `sweep merge` refuses shards of another sweep (another rig or scenario
# content, other keys or values), duplicate variants and missing ones (re-run the failed
# array task with `sbatch --array=K hil/slurm-sweep.sh`, then merge again). A misspelled key
# or a value out of range fails every task at once (exit 2), a variant that diverged fails its
# task (exit 1); either way the merge does not run. The environment can change the sweep
# without editing this file: AMB_SWEEP_DIR (sweeps/damping), AMB_SWEEP_RIG, AMB_SWEEP_SCENARIO,
# AMB_SWEEP_SHARDS (4). Kubernetes: hil/k8s-sweep.yaml runs the same sweep as an Indexed Job.
#
#SBATCH --job-name=amb-sweep
#SBATCH --array=1-4
#SBATCH --cpus-per-task=2
#SBATCH --time=00:30:00

set -euo pipefail
DIR=${AMB_SWEEP_DIR:-sweeps/damping}
N=${AMB_SWEEP_SHARDS:-4}
# shellcheck disable=SC2054 # the commas are amb-hil's value lists
SWEEP=(
    --rig "${AMB_SWEEP_RIG:-hil/rsm.toml}"
    --scenario "${AMB_SWEEP_SCENARIO:-hil/scenarios/runup-0.1hz.toml}"
    --set inner_damping.log_decrement=0.0,0.05,0.1,0.2
    --set amplifier.dead_zone=0.05,0.1,0.2
)

if [[ -n "${SLURM_ARRAY_TASK_ID:-}" ]]; then
    # An array task, in the folder it was submitted from.
    K=$SLURM_ARRAY_TASK_ID
    exec amb-hil sweep "${SWEEP[@]}" \
        --jobs "${SLURM_CPUS_PER_TASK:-2}" \
        --shard "$K/$N" \
        --out "$DIR/shard-$K"
fi

script="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/$(basename "${BASH_SOURCE[0]}")"
cd "$(dirname "$script")/.." # the repository root: the paths above are relative to it
case "${1:-}" in
"")
    mkdir -p "$DIR"
    array=$(sbatch --parsable --array="1-$N" --output="$DIR/slurm-%A_%a.out" "$script")
    array=${array%%;*} # "id;cluster" on a multi-cluster setup
    merge_cmd="amb-hil sweep merge"
    for ((k = 1; k <= N; k++)); do merge_cmd+=" $(printf '%q' "$DIR/shard-$k")"; done
    merge_cmd+=" --out $(printf '%q' "$DIR/merged")"
    merge=$(sbatch --parsable --job-name=amb-sweep-merge \
        --dependency="afterok:$array" --kill-on-invalid-dep=yes \
        --output="$DIR/merge-%j.out" --wrap "$merge_cmd")
    echo "array job $array, merge job ${merge%%;*}; result in $DIR/merged/sweep.csv"
    ;;
--local)
    amb-hil sweep "${SWEEP[@]}" --out "$DIR/whole"
    ;;
*)
    echo "usage: hil/slurm-sweep.sh [--local]   (see the comment at its top)" >&2
    exit 2
    ;;
esac
