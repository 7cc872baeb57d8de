#!/bin/bash
# Submits a sharded regolith render as a Slurm job array and the merge after it.
#
#   deploy/slurm/submit.sh --shards 16 --parallel 4 --out /shared/campaign \
#       [--scenario scenario.toml] [--layout split|shared] [--rerun 3,7] [--sbatch "-p long -t 2:00:00"] \
#       [-- more render options, e.g. --set trajectory.frames=1000]
#
# Prints the job ids as ARRAY_JOB=<id> and MERGE_JOB=<id>. --rerun IDS resubmits only those
# array task ids (after a failure; the finished frames of each are kept) and a new merge after
# them. Everything else is in render-array.sbatch and merge.sbatch beside this script.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
shards="" parallel="" out="" scenario="" layout="split" rerun="" extra_sbatch=""
while [ $# -gt 0 ]; do
    case "$1" in
        --shards) shards="$2"; shift 2 ;;
        --parallel) parallel="$2"; shift 2 ;;
        --out) out="$2"; shift 2 ;;
        --scenario) scenario="$2"; shift 2 ;;
        --layout) layout="$2"; shift 2 ;;
        --rerun) rerun="$2"; shift 2 ;;
        --sbatch) extra_sbatch="$2"; shift 2 ;;
        --) shift; break ;;
        *) echo "submit.sh: unknown option $1 (see the header of $0)" >&2; exit 2 ;;
    esac
done
[ -n "$shards" ] && [ "$shards" -ge 1 ] 2>/dev/null || { echo "submit.sh: --shards N (N >= 1) is required" >&2; exit 2; }
[ -n "$out" ] || { echo "submit.sh: --out DIR is required" >&2; exit 2; }
case "$layout" in split|shared) ;; *) echo "submit.sh: --layout split or shared" >&2; exit 2 ;; esac
# Absolute paths: the tasks run in the submission directory, but say so explicitly.
out="$(realpath -m "$out")"
[ -n "$scenario" ] && scenario="$(realpath "$scenario")"
ids="${rerun:-0-$((shards - 1))}"
[ -n "$parallel" ] && ids="$ids%$parallel"
# The settings travel in the environment (sbatch --export=ALL), which keeps commas in
# REGOLITH_ARGS intact (--export=A=x,B=y would split them).
export REGOLITH_SHARDS="$shards" REGOLITH_OUT="$out" REGOLITH_LAYOUT="$layout" REGOLITH_SCENARIO="$scenario"
export REGOLITH_ARGS="$*"
# shellcheck disable=SC2086  # extra_sbatch is a list of options
array=$(sbatch --parsable $extra_sbatch --array="$ids" --export=ALL "$here/render-array.sbatch")
array="${array%%;*}"
# shellcheck disable=SC2086
merge=$(sbatch --parsable $extra_sbatch --dependency="afterok:$array" --export=ALL "$here/merge.sbatch")
merge="${merge%%;*}"
echo "ARRAY_JOB=$array"
echo "MERGE_JOB=$merge"
echo "submit.sh: array job $array (tasks $ids, $shards shards) into $out; merge job $merge after it into $out/merged" >&2
