#!/bin/bash
# A parameter sweep spread over a Slurm cluster with a job array: one array task per shard,
# each running `amb-hil sweep --shard K/N` on the cores Slurm gives it; a dependent job merges
# the shard outputs. No scheduler code of ours: the shard index is SLURM_ARRAY_TASK_ID.
#
# Submit (from the repository root, `amb-hil` on PATH on the compute nodes):
#
#   jid=$(sbatch --parsable hil/slurm-sweep.sh)
#   sbatch --dependency=afterok:$jid --wrap \
#     "amb-hil sweep merge sweeps/damping/shard-* --out sweeps/damping/merged"
#
# The sweep below: 4 inner-damping decrements x 3 amplifier dead zones = 12 variants of the
# 0.1 Hz/s run-up, 4 shards (array tasks 1-4) of 3 variants, 2 worker threads per task.
# Variant i runs in shard (i mod 4) + 1; `sweep merge` refuses shards of different sweeps,
# duplicate variants and missing ones (re-run the failed array task, then merge again).
# Kubernetes: an Indexed Job with completions = 4 runs the same command with
# --shard $((JOB_COMPLETION_INDEX + 1))/4.
#
#SBATCH --job-name=amb-sweep
#SBATCH --array=1-4
#SBATCH --cpus-per-task=2
#SBATCH --time=00:30:00
#SBATCH --output=sweeps/damping/slurm-%A_%a.out

set -euo pipefail
N=4
K=${SLURM_ARRAY_TASK_ID:?run under sbatch --array, or set SLURM_ARRAY_TASK_ID=1..$N}
OUT=sweeps/damping/shard-$K
mkdir -p sweeps/damping

amb-hil sweep \
  --rig hil/rsm.toml \
  --scenario hil/scenarios/runup-0.1hz.toml \
  --set inner_damping.log_decrement=0.0,0.05,0.1,0.2 \
  --set amplifier.dead_zone=0.05,0.1,0.2 \
  --jobs "${SLURM_CPUS_PER_TASK:-2}" \
  --shard "$K/$N" \
  --out "$OUT"
