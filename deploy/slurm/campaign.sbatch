#!/bin/bash
# A grapple campaign as a Slurm job array: task I runs shard I/N of the recordings under
# $INPUTS into $OUT (deploy/README.md). Submit with
#   sbatch --array=0-7 --export=ALL,INPUTS=/lustre/campaign,OUT=/lustre/results deploy/slurm/campaign.sbatch
# then, after it:   sbatch --dependency=afterok:JOBID deploy/slurm/merge.sbatch
# INPUTS and OUT may be object-storage URLs (the AWS_* variables are exported with ALL).
#SBATCH --job-name=grapple-shard
#SBATCH --cpus-per-task=2
#SBATCH --mem=2G
#SBATCH --requeue
set -euo pipefail
: "${INPUTS:?set INPUTS}" "${OUT:?set OUT}"
N="${SLURM_ARRAY_TASK_COUNT:?submit as an array: sbatch --array=0-N}"
# Exit 1 or 3 with the summary line: the shard ran (some recordings failed or lost data;
# they are rows of the status table). Without it, the run did not finish: fail the task.
rc=0
line=$(grapple batch "$INPUTS" --out "$OUT" --shard "${SLURM_ARRAY_TASK_ID}/${N}" \
  --jobs "${SLURM_CPUS_PER_TASK:-1}" --quiet) || rc=$?
echo "$line"
[[ "$line" == batch:* ]] || exit "$rc"
