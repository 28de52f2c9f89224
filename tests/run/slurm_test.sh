#!/usr/bin/env bash
# `pbac sweep --executor slurm` on a real Slurm: a one-node cluster of this machine started here
# (munged, slurmctld, slurmd in the foreground, as this test's children, in a temporary folder,
# on free loopback ports), a small sweep (2 algorithms x 2 seeds on pendulum) submitted as a job
# array, one task requeued mid-run (scontrol requeue), every run finished and byte-identical in
# metrics.jsonl and eval.csv to the same runs done locally; then the daemons are stopped. If a
# daemon cannot start, the test fails with its log.
# Needs Debian's slurm-wlm and munge (scripts/install_deps.sh). Usage: slurm_test.sh PATH_TO_PBAC
set -u
pbac=$(readlink -f "$1")
tmp=$(mktemp -d)
daemons=()
cleanup() {
  for pid in "${daemons[@]}"; do kill -TERM "$pid" 2>/dev/null; done
  for pid in "${daemons[@]}"; do wait "$pid" 2>/dev/null; done
  rm -rf "$tmp"
}
trap cleanup EXIT
cd "$tmp" || exit 1
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
die() {  # die <message> <log files...>: a daemon that cannot start fails the test with its log
  echo "FAIL: $1"; shift
  for f in "$@"; do echo "---- $f"; tail -40 "$f" 2>/dev/null; done
  exit 1
}
for tool in munged mungekey slurmctld slurmd sbatch squeue scontrol; do
  command -v "$tool" >/dev/null || die "$tool not found: install Debian's slurm-wlm and munge (scripts/install_deps.sh)"
done
wait_for() {  # wait_for <seconds> <command...>: polls every 0.2 s
  local limit=$1; shift
  for ((i = 0; i < limit * 5; ++i)); do "$@" && return 0; sleep 0.2; done
  return 1
}

# ---- the cluster ---------------------------------------------------------------------------------
mkdir -p munge state spool && chmod 700 munge
mungekey --create --keyfile="$tmp/munge/munge.key" >munge/mungekey.out 2>&1 || die "mungekey failed" munge/mungekey.out
chmod 400 munge/munge.key
munged --foreground --force --key-file="$tmp/munge/munge.key" --socket="$tmp/munge/socket" \
  --pid-file="$tmp/munge/munged.pid" --seed-file="$tmp/munge/seed" --log-file="$tmp/munge/munged.log" \
  >munge/munged.out 2>&1 &
daemons+=($!)
wait_for 10 test -S "$tmp/munge/socket" || die "munged did not start" munge/munged.out munge/munged.log
read -r ctld_port slurmd_port < <(python3 -c '
import socket
socks = [socket.socket() for _ in range(2)]
for s in socks: s.bind(("127.0.0.1", 0))
print(*[s.getsockname()[1] for s in socks])')
user=$(id -un)
cat >slurm.conf <<CONF
ClusterName=pbactest
SlurmctldHost=localhost
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
AuthType=auth/munge
AuthInfo=socket=$tmp/munge/socket
CredType=cred/munge
SlurmUser=$user
SlurmdUser=$user
StateSaveLocation=$tmp/state
SlurmdSpoolDir=$tmp/spool
SlurmctldPidFile=$tmp/slurmctld.pid
SlurmdPidFile=$tmp/slurmd.pid
SlurmctldLogFile=$tmp/slurmctld.log
SlurmdLogFile=$tmp/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
MpiDefault=none
SwitchType=switch/none
KillWait=30
NodeName=localhost NodeAddr=127.0.0.1 CPUs=2 RealMemory=1000 State=UNKNOWN
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF="$tmp/slurm.conf"
slurmctld -D -i -f "$SLURM_CONF" >slurmctld.out 2>&1 &
daemons+=($!)
slurmd -D -N localhost -f "$SLURM_CONF" >slurmd.out 2>&1 &
daemons+=($!)
node_idle() { [ "$(sinfo -h -N -o %T 2>/dev/null)" = idle ]; }
wait_for 60 node_idle || die "the Slurm node did not come up" slurmctld.out slurmctld.log slurmd.out slurmd.log

# ---- the sweep -----------------------------------------------------------------------------------
grid=(--algos sac,td3 --envs pendulum --seeds 1-2 --set training.max_steps=4000
      --set training.warmup_steps=100 --set training.eval_frequency=500 --set training.eval_episodes=2
      --set model.actor_hidden_dim=16 --set model.critic_hidden_dim=16 --set logging.checkpoint_every=200)
"$pbac" sweep "${grid[@]}" --set logging.result_path="$tmp/runs" --executor slurm --dry-run --jobs 2 \
  --out "$tmp/s" >dry.out 2>&1 || fail "--dry-run: $(cat dry.out)"
grep -q "4 array task(s); submit it with: sbatch" dry.out || fail "--dry-run: $(cat dry.out)"
for option in "--signal=B:TERM@120" "--requeue" "--array=0-3%2" "--cpus-per-task=1"; do
  grep -q -- "^#SBATCH $option\$" s/slurm/sweep_0.sbatch || fail "the script has no #SBATCH $option"
done
[ -z "$(squeue -h)" ] || fail "--dry-run submitted something: $(squeue -h)"
[ ! -e s/sweep.json ] || fail "--dry-run wrote the manifest"
rm -rf s
"$pbac" sweep "${grid[@]}" --set logging.result_path="$tmp/runs" --executor slurm --jobs 2 \
  --out "$tmp/s" >submit.out 2>&1 || fail "submit: exit $? $(cat submit.out)"
job=$(sed -n 's/.*submitted job \([0-9]*\):.*/\1/p' submit.out)
[ -n "$job" ] || die "no job id in: $(cat submit.out)" slurmctld.log
grep -q -- "--array=0-3%2" s/slurm/sweep_0.sbatch || fail "the script has no --array=0-3%2"

# Requeue task 0 once it has made progress (and written a checkpoint), then let it start again at
# once: a requeued job is held for about two minutes by default (BeginTime).
log0="$tmp/s/logs/pendulum__sac__seed_001.log"
has_checkpoint() { ls "$tmp"/runs/pendulum/sac/seed_001/*/checkpoints/ckpt_*.pbac >/dev/null 2>&1; }
wait_for 60 has_checkpoint || fail "task 0 wrote no checkpoint: $(cat "$log0" 2>/dev/null)"
scontrol requeue "${job}_0" || fail "scontrol requeue ${job}_0"
requeued() { squeue -h -j "${job}_0" -o %T 2>/dev/null | grep -q PENDING; }
wait_for 30 requeued || fail "task 0 was not requeued: $(squeue -h -r -j "$job")"
scontrol update JobId="${job}_0" StartTime=now || fail "scontrol update StartTime"
"$pbac" sweep --status "$tmp/s" >status1.out 2>&1 || fail "--status while running: $(cat status1.out)"
grep -q "${job}_0 PENDING" status1.out || grep -q "${job}_0 RUNNING" status1.out \
  || fail "--status does not show the queue: $(cat status1.out)"
# A second submission while the array is queued would give a run two writers: refused.
"$pbac" sweep "${grid[@]}" --set logging.result_path="$tmp/runs" --executor slurm --out "$tmp/s" >again.out 2>&1
rc=$?
[ "$rc" = 2 ] && grep -q "is still in the Slurm queue" again.out || fail "second submission: exit $rc: $(cat again.out)"
queue_empty() { [ -z "$(squeue -h -j "$job" 2>/dev/null)" ]; }
wait_for 240 queue_empty || fail "the array did not finish: $(squeue -h -r -j "$job")"

grep -q "slurm task ${job}_0 restart 1" "$log0" || fail "task 0 did not restart: $(cat "$log0")"
grep -q "resuming" "$log0" || fail "task 0 did not resume from its checkpoint: $(cat "$log0")"
grep -q "stopped by signal 15" "$log0" || fail "task 0 did not checkpoint on the requeue's SIGTERM"
"$pbac" sweep --status "$tmp/s" >status2.out 2>&1 || fail "--status: $(cat status2.out)"
[ "$(grep -c ' done ' status2.out)" = 4 ] || fail "not every run done: $(cat status2.out)"
for d in "$tmp"/runs/pendulum/*/seed_*/*/; do
  for f in summary.json final_model.safetensors metrics.jsonl eval.csv; do
    [ -s "$d/$f" ] || fail "run folder $d has no $f"
  done
done
"$pbac" sweep "${grid[@]}" --set logging.result_path="$tmp/runs" --executor slurm --out "$tmp/s" >nothing.out 2>&1 \
  && grep -q "nothing to submit" nothing.out || fail "a finished sweep submitted again: $(cat nothing.out)"

# The same runs on this machine, without a scheduler: byte-identical.
"$pbac" sweep "${grid[@]}" --set logging.result_path="$tmp/local" --jobs 2 --out "$tmp/l" >local.out 2>&1 \
  || fail "local sweep: $(tail -2 local.out)"
for algo in sac td3; do
  for seed in 001 002; do
    a=$(ls -d "$tmp"/runs/pendulum/$algo/seed_$seed/*/); b=$(ls -d "$tmp"/local/pendulum/$algo/seed_$seed/*/)
    for f in metrics.jsonl eval.csv; do
      cmp -s "$a/$f" "$b/$f" || fail "$algo seed $seed: $f differs between Slurm and local"
    done
  done
done

if [ "$failures" -ne 0 ]; then echo "$failures check(s) failed"; exit 1; fi
echo "slurm_test: ok (job $job, task 0 requeued and resumed)"
