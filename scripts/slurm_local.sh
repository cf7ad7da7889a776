#!/usr/bin/env bash
# A single-node Slurm cluster WITH accounting on this machine, for trying navexp's Slurm launcher and for CI:
#
#   scripts/slurm_local.sh up       # install Debian's packages if missing (root), start the daemons, wait for the node
#   scripts/slurm_local.sh status   # each daemon (pid, alive?), the node's state; exit 0 only if all are up
#   scripts/slurm_local.sh down     # cancel this cluster's jobs, stop the daemons this script started
#
# Daemons (each started directly in the foreground, so the PID recorded is the daemon's; checked through
# /proc/PID/comm before it is trusted): munged, mariadbd (private data folder, TCP 127.0.0.1:$DB_PORT),
# slurmdbd (accounting: submitit needs sacct to notice a job that died without its result), slurmctld, slurmd.
# Everything lives under $NAVEXP_SLURM_DIR (default /var/tmp/navexp-slurm): configs, pid files, logs, spool,
# the database. The one file outside it is /etc/slurm/slurm.conf (where sbatch/squeue/sacct look), written only
# if absent or written by this script before (a marker line), never over somebody else's.
# Facts this relies on (measured on Debian 12, slurm-wlm 22.05, without systemd): nothing creates /run/munge,
# so it is created here; with SelectTypeParameters=CR_Core_Memory a job without --mem would take the whole
# node, so DefMemPerCPU is set; cgroup plugins are avoided (proctrack/linuxproc, task/none). `up` is
# idempotent (running daemons are kept) and takes a few seconds once the packages are installed; `down` stops
# only the PIDs in its pid files.
set -euo pipefail

DIR="${NAVEXP_SLURM_DIR:-/var/tmp/navexp-slurm}"
DB_PORT="${NAVEXP_SLURM_DB_PORT:-3307}"
CLUSTER=navexp
MARK="# written by navexp scripts/slurm_local.sh"
SLURM_CONF_PATH=/etc/slurm/slurm.conf
DAEMONS=(munged mariadbd slurmdbd slurmctld slurmd)
PKGS=(slurm-wlm slurmdbd munge mariadb-server slurm-client)

say() { echo "slurm_local: $*" >&2; }
die() { say "error: $*"; exit 1; }

pidfile() { echo "$DIR/pids/$1.pid"; }

# the daemon's PID if its pid file names a live process running that program, else nothing
alive_pid() {
    local f pid comm
    f="$(pidfile "$1")"
    [[ -s "$f" ]] || return 1
    pid="$(cat "$f")"
    [[ "$pid" =~ ^[0-9]+$ ]] || return 1
    comm="$(cat "/proc/$pid/comm" 2>/dev/null)" || return 1
    [[ "$comm" == "$1"* ]] || return 1   # comm is cut at 15 characters
    echo "$pid"
}

need_root() { [[ "$(id -u)" == 0 ]] || die "run as root (the daemons and the package install need it)"; }

install_packages() {
    local missing=()
    for b in slurmctld slurmd slurmdbd munged mariadbd mariadb-install-db sbatch sacct sacctmgr; do
        command -v "$b" >/dev/null 2>&1 || missing+=("$b")
    done
    ((${#missing[@]} == 0)) && return 0
    say "installing ${PKGS[*]} (missing: ${missing[*]})"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -q >/dev/null
    apt-get install -y -q --no-install-recommends "${PKGS[@]}" >/dev/null
    # the packages' own service start-up (systemd units, init scripts) is not used: stop anything they started
    # only if it runs from a pid file of ours (nothing else is touched)
}

write_configs() {
    mkdir -p "$DIR"/{pids,log,slurmctld,slurmd,etc} /run/munge
    chown munge:munge /run/munge
    touch "$DIR/log/munged.log"
    chown munge:munge "$DIR/log/munged.log"
    chmod 0755 /run/munge "$DIR"
    local node mem
    node="$(slurmd -C | head -n1)"                            # NodeName=... CPUs=... RealMemory=...
    mem="$(sed -n 's/.*RealMemory=\([0-9]*\).*/\1/p' <<<"$node")"
    node="$(sed "s/RealMemory=[0-9]*/RealMemory=$((mem * 9 / 10))/" <<<"$node")"
    local host
    host="$(hostname -s)"
    cat >"$DIR/etc/slurm.conf" <<EOF
$MARK (NAVEXP_SLURM_DIR=$DIR)
ClusterName=$CLUSTER
SlurmctldHost=$host
SlurmUser=root
AuthType=auth/munge
StateSaveLocation=$DIR/slurmctld
SlurmdSpoolDir=$DIR/slurmd
SlurmctldPidFile=$DIR/slurmctld/slurmctld.pid
SlurmdPidFile=$DIR/slurmd/slurmd.pid
SlurmctldLogFile=$DIR/log/slurmctld.log
SlurmdLogFile=$DIR/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
MpiDefault=none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
DefMemPerCPU=1024
ReturnToService=2
KillWait=5
MinJobAge=300
InactiveLimit=0
SlurmctldTimeout=30
SlurmdTimeout=30
AccountingStorageType=accounting_storage/slurmdbd
AccountingStorageHost=localhost
JobCompType=jobcomp/none
$node State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
    cat >"$DIR/etc/slurmdbd.conf" <<EOF
$MARK
AuthType=auth/munge
DbdHost=localhost
SlurmUser=root
PidFile=$DIR/log/slurmdbd.pid
LogFile=$DIR/log/slurmdbd.log
StorageType=accounting_storage/mysql
StorageHost=127.0.0.1
StoragePort=$DB_PORT
StorageUser=slurm
StoragePass=navexp-local
StorageLoc=slurm_acct_db
EOF
    chmod 600 "$DIR/etc/slurmdbd.conf"
    if [[ -e "$SLURM_CONF_PATH" ]] && ! grep -qF "$MARK" "$SLURM_CONF_PATH"; then
        die "$SLURM_CONF_PATH exists and was not written by this script: not touching it (another Slurm setup?)"
    fi
    mkdir -p "$(dirname "$SLURM_CONF_PATH")"
    cp "$DIR/etc/slurm.conf" "$SLURM_CONF_PATH"
}

# start_daemon NAME CMD...: start CMD in the background (it must stay in the foreground and be NAME itself)
start_daemon() {
    local name="$1"
    shift
    if pid="$(alive_pid "$name")"; then
        say "$name already running (pid $pid)"
        return 0
    fi
    "$@" >>"$DIR/log/$name.out" 2>&1 </dev/null &
    local pid=$!
    echo "$pid" >"$(pidfile "$name")"
    for _ in $(seq 50); do   # exec of setpriv -> the daemon: wait until the PID runs the daemon itself
        [[ "$(cat "/proc/$pid/comm" 2>/dev/null)" == "$name"* ]] && break
        kill -0 "$pid" 2>/dev/null || die "$name exited at once: see $DIR/log/$name.out and $DIR/log/$name.log"
        sleep 0.05
    done
    alive_pid "$name" >/dev/null || die "$name (pid $pid) is not running $name: see $DIR/log/$name.out"
    say "started $name (pid $pid)"
}

wait_for() {  # wait_for SECONDS DAEMON WHAT CMD...: until CMD succeeds; fails at once if DAEMON has died
    local t="$1" daemon="$2" what="$3"
    shift 3
    local end=$((SECONDS + t))
    until "$@" >/dev/null 2>&1; do
        alive_pid "$daemon" >/dev/null || die "$daemon died while waiting for $what: see $DIR/log/$daemon.out"
        ((SECONDS < end)) || die "timed out after ${t}s waiting for $what (logs in $DIR/log)"
        sleep 0.2
    done
}

db() { mariadb --no-defaults -S "$DIR/mysql-run/mysqld.sock" -u root "$@"; }

up() {
    need_root
    local t0=$SECONDS
    install_packages
    write_configs
    start_daemon munged setpriv --reuid=munge --regid=munge --init-groups \
        munged -F --pid-file=/run/munge/munged.pid --log-file="$DIR/log/munged.log"
    wait_for 10 munged "munge" munge -n
    if [[ ! -d "$DIR/mysql/mysql" ]]; then
        mkdir -p "$DIR/mysql"
        chown mysql:mysql "$DIR/mysql"
        mariadb-install-db --no-defaults --user=mysql --datadir="$DIR/mysql" --skip-test-db \
            --auth-root-authentication-method=socket >"$DIR/log/mariadb-install.out" 2>&1 \
            || die "mariadb-install-db failed: see $DIR/log/mariadb-install.out"
    fi
    mkdir -p "$DIR/mysql-run"
    chown mysql:mysql "$DIR/mysql-run"
    start_daemon mariadbd mariadbd --no-defaults --user=mysql --datadir="$DIR/mysql" \
        --socket="$DIR/mysql-run/mysqld.sock" --port="$DB_PORT" --bind-address=127.0.0.1 \
        --pid-file="$DIR/mysql-run/mariadbd.pid"
    wait_for 30 mariadbd "mariadb" db -e "select 1"
    db -e "CREATE USER IF NOT EXISTS 'slurm'@'127.0.0.1' IDENTIFIED BY 'navexp-local';
           CREATE USER IF NOT EXISTS 'slurm'@'localhost' IDENTIFIED BY 'navexp-local';
           GRANT ALL ON slurm_acct_db.* TO 'slurm'@'127.0.0.1'; GRANT ALL ON slurm_acct_db.* TO 'slurm'@'localhost';"
    # slurmdbd reads slurmdbd.conf beside $SLURM_CONF (env execs it: the PID is slurmdbd's)
    start_daemon slurmdbd env SLURM_CONF="$DIR/etc/slurm.conf" slurmdbd -D
    wait_for 30 slurmdbd "slurmdbd" sacctmgr -n list cluster
    if ! sacctmgr -n -P list cluster format=cluster | grep -qx "$CLUSTER"; then
        sacctmgr -i add cluster "$CLUSTER" >/dev/null
    fi
    start_daemon slurmctld slurmctld -D -f "$SLURM_CONF_PATH"
    wait_for 30 slurmctld "slurmctld" scontrol ping
    start_daemon slurmd slurmd -D -f "$SLURM_CONF_PATH"
    wait_for 30 slurmd "the node to be idle" node_idle
    say "up in $((SECONDS - t0)) s: $(sinfo -h -o '%P %D %T %c CPUs %m MB' | head -n1); accounting: slurmdbd"
}

node_idle() {
    local s
    s="$(sinfo -h -o %T 2>/dev/null | head -n1)"
    [[ "$s" == idle* || "$s" == mixed* || "$s" == allocated* ]]
}

stop_daemon() {  # stop_daemon NAME...: SIGTERM each, wait up to 15 s, then SIGKILL; only PIDs from our files
    local pids=() names=()
    for name in "$@"; do
        if pid="$(alive_pid "$name")"; then
            kill -TERM "$pid" 2>/dev/null || true
            pids+=("$pid")
            names+=("$name")
        fi
        rm -f "$(pidfile "$name").stale"
    done
    local end=$((SECONDS + 15))
    for i in "${!pids[@]}"; do
        while kill -0 "${pids[$i]}" 2>/dev/null && ((SECONDS < end)); do sleep 0.1; done
        if kill -0 "${pids[$i]}" 2>/dev/null; then
            say "${names[$i]} (pid ${pids[$i]}) still running: SIGKILL"
            kill -KILL "${pids[$i]}" 2>/dev/null || true
        fi
        say "stopped ${names[$i]} (pid ${pids[$i]})"
    done
    for name in "$@"; do rm -f "$(pidfile "$name")"; done
}

down() {
    need_root
    local t0=$SECONDS
    if alive_pid slurmctld >/dev/null; then
        scancel --quiet --full --user=root 2>/dev/null || true   # this cluster's jobs (its only user is root)
    fi
    stop_daemon slurmd slurmctld slurmdbd
    stop_daemon mariadbd munged
    say "down in $((SECONDS - t0)) s"
}

status() {
    local rc=0
    for name in "${DAEMONS[@]}"; do
        if pid="$(alive_pid "$name")"; then
            echo "$name: running (pid $pid)"
        else
            echo "$name: not running"
            rc=1
        fi
    done
    if ((rc == 0)); then
        sinfo -h -o 'node %N: %T, %c CPUs, %m MB' || rc=1
        sacctmgr -n -P list cluster format=cluster >/dev/null 2>&1 && echo "accounting: up" || { echo "accounting: down"; rc=1; }
    fi
    return $rc
}

case "${1:-}" in
    up) up ;;
    down) down ;;
    status) status ;;
    *) echo "usage: $0 up|down|status" >&2; exit 2 ;;
esac
