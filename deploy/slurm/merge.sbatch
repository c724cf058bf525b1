#!/bin/bash
# After campaign.sbatch: checks the shard manifests under $OUT and writes the campaign
# summary and status table over all of them (deploy/README.md).
#SBATCH --job-name=grapple-merge
#SBATCH --cpus-per-task=1
set -euo pipefail
: "${OUT:?set OUT}"
grapple batch merge "$OUT"
