#!/bin/bash
# After every task of slurm_batch.sh: the shards' results into the
# leaderboards, per-submission tables and the list of failures.
#   sbatch --dependency=afterany:$jid src/batch/deploy/slurm_merge.sh OUT
#SBATCH --job-name=exobench-merge
#SBATCH --cpus-per-task=1
#SBATCH --mem=2G
#SBATCH --time=00:30:00
set -euo pipefail
out=$1
exec exobench merge "$out" --out "$out"
