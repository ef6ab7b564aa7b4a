#!/usr/bin/env bash
#SBATCH --job-name=mmuav-campaign
#SBATCH --array=0-15
#SBATCH --cpus-per-task=8
#SBATCH --mem=4G
#SBATCH --time=01:00:00
#SBATCH --output=logs/%x-%A_%a.out
# A Monte Carlo campaign as a Slurm job array (docs/cluster.md).
#
#   jid=$(sbatch --parsable scripts/campaign.sbatch scenarios/campaign-paper-envelope.toml out/envelope 1000 16)
#   sbatch --dependency=afterok:$jid --wrap "target/release/mmuav-sim merge out/envelope --out out/envelope-merged"
#
# Arguments: campaign file, output directory, runs, shard count (= the array size; 16 for
# --array=0-15). The shard index is this task's SLURM_ARRAY_TASK_ID, given explicitly so that one
# failed task can be re-run alone with `sbatch --array=7 scripts/campaign.sbatch ... 16`.
# (Without --shard, mmuav-sim reads SLURM_ARRAY_TASK_ID - SLURM_ARRAY_TASK_MIN of
# SLURM_ARRAY_TASK_COUNT itself, which is right for a whole array but not for a re-run of one task.)
set -euo pipefail
FILE=${1:-scenarios/campaign-paper-envelope.toml}
OUT=${2:-out/envelope}
RUNS=${3:-1000}
SHARDS=${4:-16}
mkdir -p logs "$OUT"
exec target/release/mmuav-sim campaign "$FILE" --out "$OUT" --runs "$RUNS" \
    --shard "${SLURM_ARRAY_TASK_ID:?not in a Slurm array}/$SHARDS" \
    --jobs "${SLURM_CPUS_PER_TASK:-1}" --no-plots
