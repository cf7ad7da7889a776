#!/usr/bin/env bash
# Reproduce the paper's comparisons in two commands:
#   scripts/reproduce_paper.sh [OUT]                 # 1. sweep every fig* experiment over SEEDS seeds
#   python -m analysis.report OUT -o OUT/report      # 2. the report (the script runs it too unless NO_REPORT=1)
# Environment: EXPERIMENTS (default "fig10 fig11 fig12 fig13 fig14 fig15"), SEEDS (default 10),
# PYTHON (default python), JOBS (joblib n_jobs, default -1 = all cores), EXTRA (more overrides).
# A bundle conf/experiment/<name>.yaml that does not exist yet is skipped with a warning. Progress (runs done
# of total, failures, time left) is printed every few seconds from the summaries on disk.
set -u
cd "$(dirname "$0")/.."
OUT=${1:-runs/paper/$(date +%Y-%m-%d_%H-%M-%S)}
EXPERIMENTS=${EXPERIMENTS:-"fig10 fig11 fig12 fig13 fig14 fig15"}
SEEDS=${SEEDS:-10}
PYTHON=${PYTHON:-python}
JOBS=${JOBS:--1}
EXTRA=${EXTRA:-}
mkdir -p "$OUT"
t0=$(date +%s)

progress() {  # progress <sweep dir> <log file> <label>
  "$PYTHON" - "$1" "$2" "$3" "$t0" <<'PY'
import json, pathlib, re, sys, time
sweep, logf, label, t0 = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2]), sys.argv[3], float(sys.argv[4])
try:
    total = len(set(re.findall(r"\t#(\d+) : ", logf.read_text(errors="replace"))))
except OSError:
    total = 0
done = fail = 0
for p in sweep.glob("*/summary.json"):
    try:
        s = json.loads(p.read_text())
    except ValueError:
        continue
    if s.get("finished"):
        done += 1
        fail += s.get("status") not in ("ok", "collision", "timeout")
el = time.time() - t0
left = f"{el / done * (total - done):.0f} s" if done and total >= done else "?"
print(f"[{label}] runs done {done}/{total or '?'}, failures {fail}, elapsed {el:.0f} s, time left ~{left}",
      flush=True)
PY
}

# The factors each bundle is swept over, and what varies across repetitions (SEEDARG: the run seed, which
# changes the disturbance, or the layout seed, which moves the unknown obstacles), from the bundles' headers.
sweep_args() {
  SEEDARG="seed=range($SEEDS)"
  case "$1" in
    fig10_planner) ARGS=(planner=nn_penalty,nn_escape) ;;
    fig11_avoider) ARGS=(avoider=nn1,nn2,plain,emotional env.layout.kind=dead_end,field)
        SEEDARG="env.layout.seed=range($((SEEDS * 5)))" ;;
    fig11_dead_end|fig11_field) ARGS=(avoider=nn1,nn2,plain,emotional) ;;
    fig12_discontinuity) ARGS=(tracker.limiter=true,false
        "env.path=[[0.2,1.0],[1.2,1.0],[1.7657,1.5657]],[[0.2,1.0],[1.2,1.0],[1.2,1.8]],[[0.2,1.0],[1.2,1.0],[0.6343,1.5657]]") ;;
    fig13_mass_change) ARGS=(tracker=pd,rbf_rls,rbf_rls_paper,rbf_lms,oracle) ;;
    fig14_rule1) ARGS=(rule1=true,false env.layout.kind=small,large)
        SEEDARG="env.layout.seed=range($SEEDS)" ;;
    fig15_moving) ARGS=(avoider=none,plain,emotional) ;;
    *) ARGS=() ;;
  esac
}

# every name in EXPERIMENTS selects the bundles conf/experiment/<name>*.yaml (fig12 -> fig12_discontinuity)
BUNDLES=()
for e in $EXPERIMENTS; do
  found=0
  for f in conf/experiment/"$e"*.yaml; do
    [ -f "$f" ] || continue
    BUNDLES+=("$(basename "$f" .yaml)")
    found=1
  done
  [ "$found" = 1 ] || echo "reproduce_paper: WARNING: no conf/experiment/$e*.yaml yet; skipping $e" >&2
done

status=0
for e in "${BUNDLES[@]}"; do
  sweep_args "$e"
  sweep="$OUT/$e"
  log="$OUT/$e.log"
  echo "reproduce_paper: $e -> $sweep ($SEEDARG ${ARGS[*]})"
  # shellcheck disable=SC2086
  "$PYTHON" -m navexp.run -m "experiment=$e" "$SEEDARG" \
      "hydra.launcher.n_jobs=$JOBS" "hydra.sweep.dir=$sweep" "${ARGS[@]}" $EXTRA >"$log" 2>&1 &
  pid=$!
  while kill -0 "$pid" 2>/dev/null; do
    sleep 5
    kill -0 "$pid" 2>/dev/null && progress "$sweep" "$log" "$e"
  done
  wait "$pid"
  rc=$?
  progress "$sweep" "$log" "$e"
  if [ "$rc" -ne 0 ]; then
    echo "reproduce_paper: $e: the sweep exited with $rc (see $log)" >&2
    status=1
  fi
done
echo "reproduce_paper: sweeps finished in $(( $(date +%s) - t0 )) s; output in $OUT"
if [ "${NO_REPORT:-0}" != "1" ]; then
  "$PYTHON" -m analysis.report "$OUT" -o "$OUT/report" || status=1
fi
exit $status
