#!/bin/bash
# regolith on a Slurm job array: one array task per shard of the sequence, all tasks writing
# into one output tree on a shared file system, then deploy/slurm/merge.sbatch (submitted with
# --dependency=afterok on this array) merges them. deploy/slurm/submit.sh submits both.
#
#   N=16 K=4    # 16 shards, at most 4 running at once
#   sbatch --array=0-$((N-1))%$K \
#       --export=ALL,REGOLITH_SHARDS=$N,REGOLITH_OUT=/shared/campaign,REGOLITH_SCENARIO=$PWD/scenario.toml \
#       deploy/slurm/render-array.sbatch
#
# Array task ids are the shard indices 0..N-1 (shard id+1 of N). REGOLITH_SHARDS pins N, so a
# rerun of failed tasks alone (sbatch --array=3,7 ... with the same REGOLITH_SHARDS) renders
# the same shards; without it the first submission's SLURM_ARRAY_TASK_COUNT is used.
#
# Environment (set with --export or in the submitting shell; sbatch passes it on by default):
#   REGOLITH_OUT       output tree (required): shards in $REGOLITH_OUT/shard-NNNN (layout
#                      split, the default) or all in $REGOLITH_OUT/shared (layout shared)
#   REGOLITH_SCENARIO  scenario TOML (absolute path; empty: the built-in default)
#   REGOLITH_ARGS      more render options, e.g. "--set trajectory.frames=1000 --spp 64"
#   REGOLITH_LAYOUT    split | shared
#   REGOLITH_SHARDS    number of shards (see above)
#   REGOLITH           the regolith binary (default: regolith on the PATH)
#
# Each task runs `regolith render --shard-from-env --resume`: a task killed at any instant
# (scancel, a node failure, the time limit) loses at most the frame in flight, and rerunning it
# keeps every finished frame. Frames being rendered are claimed (.regolith/claims), so two tasks
# on one folder never render the same frame at once; a dead task's claims are taken over at
# once on the same node and after REGOLITH_CLAIM_LEASE_S (60 s) from another node.
#
#SBATCH --job-name=regolith-render
#SBATCH --cpus-per-task=2
#SBATCH --output=regolith-render-%A_%a.out
set -euo pipefail

: "${REGOLITH_OUT:?set REGOLITH_OUT to the output tree (on a file system every node sees)}"
: "${SLURM_ARRAY_TASK_ID:?submit this script as a job array: sbatch --array=0-N ...}"
export REGOLITH_SHARDS="${REGOLITH_SHARDS:-${SLURM_ARRAY_TASK_COUNT:?}}"
case "${REGOLITH_LAYOUT:-split}" in
    split) out="$REGOLITH_OUT/$(printf 'shard-%04d' "$SLURM_ARRAY_TASK_ID")" ;;
    shared) out="$REGOLITH_OUT/shared" ;;
    *) echo "REGOLITH_LAYOUT=$REGOLITH_LAYOUT: expected split or shared" >&2; exit 2 ;;
esac
mkdir -p "$REGOLITH_OUT"
scenario=()
[ -n "${REGOLITH_SCENARIO:-}" ] && scenario=("$REGOLITH_SCENARIO")
echo "regolith task ${SLURM_ARRAY_JOB_ID:-?}_$SLURM_ARRAY_TASK_ID on $(hostname -s): shard $((SLURM_ARRAY_TASK_ID + 1))/$REGOLITH_SHARDS into $out"
# exec: the scheduler's signals reach regolith itself.
# shellcheck disable=SC2086  # REGOLITH_ARGS is a list of options
exec "${REGOLITH:-regolith}" render "${scenario[@]}" --shard-from-env --resume \
    --threads "${SLURM_CPUS_PER_TASK:-1}" --out "$out" ${REGOLITH_ARGS:-}
