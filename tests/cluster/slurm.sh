#!/usr/bin/env bash
# The Slurm workflow of the README on a real Slurm: Debian's slurmctld, slurmd, slurm-client
# and munge (22.05), installed with apt-get if missing, one node, started here as root on
# private ports and sockets and stopped by PID at the end.
#
# A 6-frame sequence in a 3-task array (2 frames each) with 2 tasks running at once, submitted
# by deploy/slurm/submit.sh with its merge job (--dependency=afterok); task 1 is cancelled
# (scancel) in the middle of its second frame. Then: the merge job never starts
# (DependencyNeverSatisfied), regolith merge refuses the folders naming shard 2/3, task 1 alone
# is resubmitted (--rerun 1), keeps its finished frame and renders the other, its merge job
# runs, and the merged folder is compared with a single run, bit for bit, bookkeeping included.
#
# Needs root and apt (the CI machine has both). ./run-tests runs it when REGOLITH_REQUIRE_SLURM=1
# (as .ci/run sets); then any failure, including Slurm not starting, fails the run.
# Usage: tests/cluster/slurm.sh [path/to/regolith]
set -euo pipefail
repo="$(cd "$(dirname "$0")/../.." && pwd)"
bin="$(realpath "${1:-$repo/target/release/regolith}")"
t0=$(date +%s)
passed=0
say() { echo "slurm: $*"; }
pass() { passed=$((passed + 1)); say "ok: $*"; }
fail() {
    say "FAILED: $*"
    for f in "$work"/slurmctld.log "$work"/slurmd.log "$work"/munge/munged.log "$work"/logs/*.out; do
        [ -f "$f" ] && { echo "----- $f (last 30 lines)"; tail -n 30 "$f"; }
    done
    echo "slurm: $passed passed, 1 failed"
    exit 1
}

[ "$(id -u)" = 0 ] || { echo "slurm: FAILED: needs root (to install and start slurmctld, slurmd and munged)"; echo "slurm: 0 passed, 1 failed"; exit 1; }
[ -x "$bin" ] || { echo "slurm: FAILED: no regolith binary at $bin (cargo build --release)"; echo "slurm: 0 passed, 1 failed"; exit 1; }

# Install what is missing.
if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null || ! command -v sbatch >/dev/null || ! command -v munged >/dev/null; then
    command -v apt-get >/dev/null || { echo "slurm: FAILED: Slurm is not installed and there is no apt-get"; echo "slurm: 0 passed, 1 failed"; exit 1; }
    say "installing slurmctld slurmd slurm-client munge with apt-get"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq >/dev/null
    apt-get install -y -qq --no-install-recommends slurmctld slurmd slurm-client munge >/dev/null
fi
say "$(slurmctld -V), $(munged --version 2>&1 | head -1 | awk '{print $1}')"

work="$(mktemp -d /tmp/regolith-slurm.XXXXXX)"
chmod 755 "$work"
mkdir -p "$work/munge" "$work/state" "$work/spool" "$work/logs"
chown munge:munge "$work/munge"
chmod 755 "$work/munge"
pids=()
cleanup() {
    local rc=$?
    if [ -n "${SLURM_CONF:-}" ] && [ -f "$SLURM_CONF" ]; then scancel --quiet --user=root 2>/dev/null || true; fi
    for ((i = ${#pids[@]} - 1; i >= 0; i--)); do kill "${pids[i]}" 2>/dev/null || true; done
    for p in "${pids[@]}"; do wait "$p" 2>/dev/null || true; done
    [ $rc -eq 0 ] && rm -rf "$work"
    exit $rc
}
trap cleanup EXIT

# munged as the munge user, in the foreground (its PID is ours to stop), on a private socket.
[ -s /etc/munge/munge.key ] || runuser -u munge -- mungekey --create --keyfile=/etc/munge/munge.key
sock="$work/munge/munge.socket"
runuser -u munge -- /usr/sbin/munged --foreground --socket="$sock" --pid-file="$work/munge/munged.pid" \
    --log-file="$work/munge/munged.log" --seed-file="$work/munge/munged.seed" 2>"$work/munged.err" &
pids+=($!)
for _ in $(seq 100); do [ -S "$sock" ] && break; sleep 0.1; done
munge --socket="$sock" -n | unmunge --socket="$sock" >/dev/null || fail "munged does not answer on $sock"
pass "munged runs (pid ${pids[0]})"

# One node, this host, on two free ports.
host="$(hostname -s)"
read -r p1 p2 < <(python3 -c 'import socket
s=[socket.socket() for _ in range(2)]
[x.bind(("127.0.0.1",0)) for x in s]
print(*[x.getsockname()[1] for x in s])')
export SLURM_CONF="$work/slurm.conf"
cat >"$SLURM_CONF" <<EOF
ClusterName=regolith-test
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$p1
SlurmdPort=$p2
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$sock
CredType=cred/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerParameters=sched_interval=1
MinJobAge=3600
KillWait=2
ReturnToService=2
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/slurmctld.log
SlurmdLogFile=$work/slurmd.log
NodeName=$host NodeAddr=127.0.0.1 CPUs=2 State=UNKNOWN
PartitionName=regolith Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
slurmctld -D -i -f "$SLURM_CONF" >"$work/slurmctld.out" 2>&1 &
pids+=($!)
slurmd -D -f "$SLURM_CONF" >"$work/slurmd.out" 2>&1 &
pids+=($!)
for _ in $(seq 120); do
    sinfo -h -o '%T' 2>/dev/null | grep -qx idle && break
    sleep 0.5
done
sinfo -h -o '%T' 2>/dev/null | grep -qx idle || fail "Slurm did not start: sinfo shows no idle node ($(sinfo 2>&1 | tr '\n' ' '))"
pass "slurmctld (pid ${pids[1]}) and slurmd (pid ${pids[2]}) up: $(sinfo -h -o '%P %D node(s) %T %c CPUs' | head -1)"

job_state() { scontrol show job "$1" 2>/dev/null | grep -o 'JobState=[A-Z_]*' | head -1 | cut -d= -f2; }
job_reason() { squeue -h -j "$1" -o '%r' 2>/dev/null | head -1; }
wait_until() { # seconds, description, command...
    local deadline=$(($(date +%s) + $1)) what="$2"
    shift 2
    until "$@"; do
        [ "$(date +%s)" -lt $deadline ] || fail "timed out waiting for $what"
        sleep 0.2
    done
}

# The scene: 6 frames, each a few seconds on one core, so a task can be caught mid-frame.
args=(--width 128 --height 128 --spp 192 --set trajectory.frames=6 --set exposure.preview_size=32 --set exposure.preview_spp=4)
"$bin" render "${args[@]}" --quiet --out "$work/single"
pass "single run: $(ls "$work/single/images" | wc -l) frames"

out="$work/campaign"
export REGOLITH="$bin"
sub=$("$repo/deploy/slurm/submit.sh" --shards 3 --parallel 2 --out "$out" --sbatch "--chdir=$work/logs --cpus-per-task=1" -- "${args[@]}")
array=$(sed -n 's/^ARRAY_JOB=//p' <<<"$sub")
merge=$(sed -n 's/^MERGE_JOB=//p' <<<"$sub")
[ -n "$array" ] && [ -n "$merge" ] || fail "submit.sh printed no job ids: $sub"
pass "submitted array job $array (--array=0-2%2) and merge job $merge (afterok)"

# Two tasks run at once, never three.
running() { [ "$(squeue -h -j "$array" -t RUNNING | wc -l)" -eq 2 ]; }
wait_until 60 "two running tasks" running
[ "$(squeue -h -j "$array" -t RUNNING | wc -l)" -eq 2 ] || fail "expected 2 tasks running"
pass "2 of 3 array tasks running at once: $(squeue -h -j "$array" -o '%i:%T' | tr '\n' ' ')"

# Cancel task 1 (shard 2/3: frames 1 and 4) while it renders its second frame.
s1="$out/shard-0001"
wait_until 120 "task 1 to finish frame 1 and claim frame 4" test -f "$s1/.regolith/frames/000001.json" -a -f "$s1/.regolith/claims/000004"
scancel "${array}_1"
gone() { [ -z "$(squeue -h -j "$1")" ]; }
wait_until 30 "task 1 to end" gone "${array}_1"
[ "$(job_state "${array}_1")" = CANCELLED ] || fail "task 1 is $(job_state "${array}_1"), expected CANCELLED"
[ ! -f "$s1/.regolith/frames/000004.json" ] || fail "task 1 finished frame 4 before it was cancelled"
pass "task ${array}_1 cancelled mid-frame 4 (frame 1 finished; claim of frame 4 left behind: $(ls "$s1/.regolith/claims" | tr '\n' ' '))"

others_done() { [ "$(job_state "${array}_0") $(job_state "${array}_2")" = "COMPLETED COMPLETED" ]; }
wait_until 120 "tasks 0 and 2" others_done
held() { [ "$(job_reason "$merge")" = DependencyNeverSatisfied ]; }
wait_until 30 "the merge job to be held" held
pass "merge job $merge held: $(job_reason "$merge")"
scancel "$merge"

# regolith merge refuses the incomplete shard by name, and writes nothing.
set +e
refusal=$("$bin" merge "$work/refused" "$out"/shard-* 2>&1)
rc=$?
set -e
[ $rc -eq 2 ] || fail "merge of an incomplete campaign exited $rc, expected 2: $refusal"
grep -q "shard-0001 (shard 2/3) is incomplete" <<<"$refusal" || fail "merge did not name shard 2/3: $refusal"
[ ! -e "$work/refused" ] || fail "a refused merge wrote $work/refused"
pass "regolith merge refuses: $(grep -o 'shard-0001 (shard 2/3) is incomplete[^;]*' <<<"$refusal")"

# Resubmit task 1 alone; its new merge job runs after it.
sub=$("$repo/deploy/slurm/submit.sh" --shards 3 --rerun 1 --out "$out" --sbatch "--chdir=$work/logs --cpus-per-task=1" -- "${args[@]}")
rerun=$(sed -n 's/^ARRAY_JOB=//p' <<<"$sub")
merge=$(sed -n 's/^MERGE_JOB=//p' <<<"$sub")
ended() { case "$(job_state "$1")" in COMPLETED | FAILED | CANCELLED | TIMEOUT | NODE_FAIL) true ;; *) false ;; esac; }
wait_until 120 "the rerun's merge job" ended "$merge"
[ "$(job_state "${rerun}_1")" = COMPLETED ] || fail "rerun task ${rerun}_1 is $(job_state "${rerun}_1")"
[ "$(job_state "$merge")" = COMPLETED ] || fail "merge job $merge is $(job_state "$merge")"
log="$work/logs/regolith-render-${rerun}_1.out"
grep -q "1 frame(s) to render into $s1 (1 already done)" "$log" || fail "the rerun did not keep frame 1: $(cat "$log")"
pass "rerun ${rerun}_1 kept frame 1 and rendered frame 4; merge job $merge COMPLETED"

# Bit for bit a single run, bookkeeping included; nothing in flight left anywhere.
diff -r "$work/single" "$out/merged" >"$work/diff.txt" 2>&1 || fail "merged folder differs from the single run: $(head -5 "$work/diff.txt")"
left=$(find "$out" \( -name '*.partial' -o -path '*/claims/*' \) | wc -l)
[ "$left" -eq 0 ] || fail "$left temporaries or claims left in $out: $(find "$out" -name '*.partial' -o -path '*/claims/*')"
pass "merged folder identical to the single run ($(find "$out/merged" -type f | wc -l) files, diff -r), no temporaries or claims left"

say "$passed checks in $(($(date +%s) - t0)) s"
echo "slurm: $passed passed, 0 failed"
