#!/usr/bin/env bash
# Check `cosim sweep --scheduler` against a Dask cluster started by hand on this machine:
# a `dask scheduler` on a free port, one single-threaded `dask worker`, a 2-point sweep run on them,
# then both stopped (also on failure or Ctrl-C). Prints "dask scheduler check: OK" and exits 0 on success.
#
#   scripts/dask_scheduler_check.sh            # uses $PYTHON, else .venv/bin/python, else python3
#   PYTHON=/path/to/venv/bin/python scripts/dask_scheduler_check.sh
#
# The scheduler and the worker run with the same Python as the sweep, and with this checkout first on
# PYTHONPATH, so that the worker imports this clone's cosim (a worker must run the same code as the client).
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
if [[ -n "${PYTHON:-}" ]]; then PY=$PYTHON
elif [[ -x "$ROOT/.venv/bin/python" ]]; then PY=$ROOT/.venv/bin/python
else PY=python3; fi
export PYTHONPATH="$ROOT${PYTHONPATH:+:$PYTHONPATH}"

WORK=$(mktemp -d "${TMPDIR:-/tmp}/cosim-dask-check.XXXXXX")
SCHEDULER_PID=""
WORKER_PID=""
cleanup() {
    # stop what this script started, by its process id: the worker (its nanny stops the worker process) first
    for pid in "$WORKER_PID" "$SCHEDULER_PID"; do
        if [[ -n "$pid" ]] && kill -0 "$pid" 2>/dev/null; then
            kill -TERM "$pid" 2>/dev/null || true
            for _ in $(seq 1 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
            kill -KILL "$pid" 2>/dev/null || true
        fi
    done
    rm -rf "$WORK"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

fail() {
    echo "dask scheduler check: FAILED: $*" >&2
    for log in "$WORK"/scheduler.log "$WORK"/worker.log; do
        [[ -f "$log" ]] && { echo "--- $log (last lines)" >&2; tail -n 15 "$log" >&2; }
    done
    exit 1
}

# 1. a scheduler on a free port (--port 0), its address written to a scheduler file
"$PY" -m dask scheduler --host 127.0.0.1 --port 0 --no-dashboard --scheduler-file "$WORK/scheduler.json" \
    >"$WORK/scheduler.log" 2>&1 &
SCHEDULER_PID=$!
for _ in $(seq 1 300); do
    [[ -s "$WORK/scheduler.json" ]] && break
    kill -0 "$SCHEDULER_PID" 2>/dev/null || fail "the scheduler exited"
    sleep 0.1
done
[[ -s "$WORK/scheduler.json" ]] || fail "no scheduler file after 30 s"
ADDRESS=$("$PY" -c 'import json, sys; print(json.load(open(sys.argv[1]))["address"])' "$WORK/scheduler.json")

# 2. one worker process with one thread, as the embedded cluster uses
"$PY" -m dask worker "$ADDRESS" --nthreads 1 --nworkers 1 --no-dashboard --name cosim-check \
    --local-directory "$WORK/worker" >"$WORK/worker.log" 2>&1 &
WORKER_PID=$!

# 3. a tiny sweep on that cluster (cosim waits up to 20 s for the worker to register)
cat >"$WORK/tiny.toml" <<EOF
base = "$ROOT/scenarios/sim1_legs13.toml"
name = "dask-check"
[set]
start = [0.0, -0.232, -0.724]
duration = 1.5
[grid]
controller_period = [0.01, 0.05]
EOF
"$PY" -m cosim.cli sweep "$WORK/tiny.toml" -o "$WORK/out" --scheduler "$ADDRESS" --json >"$WORK/result.json" \
    || fail "cosim sweep --scheduler $ADDRESS exited with status $?"

# 4. two rows, both converged, computed on the external worker
"$PY" - "$WORK/result.json" <<'EOF' || fail "unexpected sweep result"
import json, sys
result = json.load(open(sys.argv[1]))
rows = result["rows"]
assert [r["point"] for r in rows] == [0, 1], rows
assert all(r["converged"] and r["stop_reason"] == "completed" for r in rows), rows
report = open(result["table"].rsplit("/", 1)[0] + "/sweep.md").read()
assert "(external cluster tcp://" in report, "the sweep did not run on the external cluster"
print(f"{len(rows)} runs on the external cluster, table {result['table']}")
EOF
echo "dask scheduler check: OK (scheduler $ADDRESS)"
