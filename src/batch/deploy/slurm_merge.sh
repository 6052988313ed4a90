#!/bin/bash
# After every task of slurm_batch.sh: the shards' results into the
# leaderboards, per-submission tables and the list of failures, in OUT.
#   sbatch --dependency=afterany:$jid src/batch/deploy/slurm_merge.sh OUT
# afterany, so the merge runs however the tasks ended: it refuses, naming
# them, shards that did not finish (requeue those, then merge again).
# - exobench: $EXOBENCH, else `exobench` on PATH, as for slurm_batch.sh.
# - Logs: exobench-merge-<job>.log in the directory sbatch ran in.
# - Exit status: 0 when merged, also when some trials failed (listed in
#   OUT/failures.csv and the log); 1 when a shard has not finished.
#SBATCH --job-name=exobench-merge
#SBATCH --cpus-per-task=1
#SBATCH --mem=2G
#SBATCH --time=00:30:00
#SBATCH --output=%x-%j.log
set -euo pipefail
if [ $# -ne 1 ]; then
  echo "usage: sbatch --dependency=afterany:JOB slurm_merge.sh OUT" >&2
  exit 2
fi
out=$1
exe=${EXOBENCH:-$(command -v exobench || true)}
if [ -z "$exe" ] || [ ! -x "$exe" ]; then
  echo "exobench not found: set EXOBENCH to its path before sbatch (it is '${EXOBENCH:-}', and PATH has none)" >&2
  exit 1
fi
echo "exobench-merge: job ${SLURM_JOB_ID:-?} on $(hostname), $("$exe" --version)"
exec "$exe" merge "$out" --out "$out" --ok-with-failures
