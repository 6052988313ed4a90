#!/bin/bash
# A Slurm job array scoring one shard per task (shards are 0-based):
#   jid=$(sbatch --parsable --array=0-3 src/batch/deploy/slurm_batch.sh SUBMISSIONS OUT)
#   sbatch --dependency=afterany:$jid src/batch/deploy/slurm_merge.sh OUT
# Every task writes its trials into OUT (a shared file system); the merge
# then writes the leaderboards a single run would. Exit status 3 means some
# trials failed (listed in OUT/shard_<i>_of_<n>.json); the merge still runs.
#SBATCH --job-name=exobench-batch
#SBATCH --cpus-per-task=2
#SBATCH --mem=2G
#SBATCH --time=02:00:00
set -euo pipefail
root=$1
out=$2
exec exobench batch "$root" --out "$out" \
  --shard "${SLURM_ARRAY_TASK_ID}/${SLURM_ARRAY_TASK_COUNT}" \
  -j "${SLURM_CPUS_PER_TASK:-1}"
