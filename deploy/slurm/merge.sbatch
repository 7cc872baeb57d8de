#!/bin/bash
# The last step of deploy/slurm/render-array.sbatch: merges the shard folders of
# $REGOLITH_OUT into $REGOLITH_OUT/merged, byte for byte what a single run writes. Submit it
# after the array:
#
#   sbatch --dependency=afterok:$ARRAY_JOB_ID --export=ALL,REGOLITH_OUT=/shared/campaign deploy/slurm/merge.sbatch
#
# afterok waits for every task to succeed; if one failed, this job never starts (squeue shows
# DependencyNeverSatisfied): rerun the failed task ids with the same REGOLITH_SHARDS, then
# submit this again with --dependency=afterok on the rerun. regolith merge checks for itself
# too: it refuses (exit 2) shards of different scenarios, missing or damaged frames and shards
# still rendering, naming the folder and shard, and writes nothing then.
#
# Environment: REGOLITH_OUT (required), REGOLITH_LAYOUT (split | shared, as for the array),
# REGOLITH_MERGE_ARGS (default --link: hard links, no second copy of the frames; regolith never
# rewrites a file in place, so the shards and the merge cannot change each other), REGOLITH.
#
#SBATCH --job-name=regolith-merge
#SBATCH --cpus-per-task=1
#SBATCH --output=regolith-merge-%j.out
set -euo pipefail

: "${REGOLITH_OUT:?set REGOLITH_OUT to the output tree of the array}"
shopt -s nullglob
case "${REGOLITH_LAYOUT:-split}" in
    split) inputs=("$REGOLITH_OUT"/shard-*) ;;
    shared) inputs=("$REGOLITH_OUT/shared") ;;
    *) echo "REGOLITH_LAYOUT=$REGOLITH_LAYOUT: expected split or shared" >&2; exit 2 ;;
esac
if [ ${#inputs[@]} -eq 0 ]; then
    echo "no shard folders in $REGOLITH_OUT" >&2
    exit 2
fi
# shellcheck disable=SC2086
exec "${REGOLITH:-regolith}" merge "$REGOLITH_OUT/merged" "${inputs[@]}" ${REGOLITH_MERGE_ARGS:---link}
