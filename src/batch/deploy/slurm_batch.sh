#!/bin/bash
# A Slurm job array scoring one shard per task (task i of N scores shard
# i/N), then a merge of their outputs (see the batch guide, `cargo doc`,
# exobench::guide::batch):
#   export EXOBENCH=/path/to/exobench
#   jid=$(sbatch --parsable --array=0-3 src/batch/deploy/slurm_batch.sh SUBMISSIONS OUT)
#   sbatch --dependency=afterany:$jid src/batch/deploy/slurm_merge.sh OUT
# - exobench: $EXOBENCH (sbatch passes the submitting shell's variables),
#   else `exobench` on the task's PATH; neither, and the task fails saying so.
# - Resources: the defaults below; override them on the sbatch line
#   (-c, --mem, --time, -o) or with sbatch's own variables (SBATCH_MEM_PER_NODE,
#   SBATCH_TIMELIMIT, SBATCH_PARTITION, SBATCH_ACCOUNT, SBATCH_OUTPUT).
#   exobench runs SLURM_CPUS_PER_TASK trials at a time.
# - Logs: exobench-batch-<job>_<task>.log in the directory sbatch ran in.
# - Exit status: 0 when the shard ran to its end, also when some of its
#   trials failed (they are listed in the log and OUT/shard_<i>_of_<N>.json,
#   and the merge reports them), so an afterok chain goes on; anything else
#   is a failed task, to requeue.
# Every task writes its trials into OUT (a shared file system).
#SBATCH --job-name=exobench-batch
#SBATCH --cpus-per-task=2
#SBATCH --mem=2G
#SBATCH --time=02:00:00
#SBATCH --output=%x-%A_%a.log
set -euo pipefail
if [ $# -ne 2 ]; then
  echo "usage: sbatch --array=0-<N-1> slurm_batch.sh SUBMISSIONS OUT" >&2
  exit 2
fi
root=$1
out=$2
exe=${EXOBENCH:-$(command -v exobench || true)}
if [ -z "$exe" ] || [ ! -x "$exe" ]; then
  echo "exobench not found: set EXOBENCH to its path before sbatch (it is '${EXOBENCH:-}', and PATH has none)" >&2
  exit 1
fi
: "${SLURM_ARRAY_TASK_ID:?not an array task: submit with sbatch --array=0-<N-1>}"
# The shard is the task's place in the array, so --array=1-4 works too; a
# gap (--array=0,2,5) would leave trials unscored.
first=${SLURM_ARRAY_TASK_MIN:-0}
count=${SLURM_ARRAY_TASK_COUNT:?}
if [ $((${SLURM_ARRAY_TASK_MAX:-$((first + count - 1))} - first + 1)) -ne "$count" ]; then
  echo "the array has gaps (tasks $first..${SLURM_ARRAY_TASK_MAX:-}, $count of them): give a range, --array=0-<N-1>" >&2
  exit 2
fi
shard="$((SLURM_ARRAY_TASK_ID - first))/$count"
echo "exobench-batch: job ${SLURM_ARRAY_JOB_ID:-?} task $SLURM_ARRAY_TASK_ID, shard $shard, ${SLURM_CPUS_PER_TASK:-1} CPUs on $(hostname), $("$exe" --version)"
# --ok-with-failures: failed trials, listed, are not a failed task.
exec "$exe" batch "$root" --out "$out" --shard "$shard" \
  -j "${SLURM_CPUS_PER_TASK:-1}" --ok-with-failures
