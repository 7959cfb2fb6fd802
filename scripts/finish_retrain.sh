#!/usr/bin/env bash
# After a training run has finished: every measurement the shipped policy's issues ask for, in
# order, each step's output kept in RUN/finish/. A step whose output exists is skipped, so a
# killed run of this script resumes; delete RUN/finish to measure again from the start (a step
# run again does not invalidate the later ones). Nothing is shipped: the candidate lands in
# RUN/finish/candidate, and copying it to models/policies/walk is a reviewed commit of its own.
#
#   bash scripts/finish_retrain.sh runs/walk_v3_ppo [ENV_ID]
#
# ENV_ID (the protocol's environment) defaults to the one the run trained on (its config.yaml).
# EPISODES (100), DEPLOY_EPISODES (20), DEPLOY_SECONDS (20) and ESTIMATION_EPISODES (30)
# shrink it for a smoke run.
#
# 1. select: best/ among the newest checkpoints, 100 seeded episodes each (train/selection.py);
#    a finished training run has done this already (RUN/select/selection.json), so it is kept
# 2. ship into RUN/finish/candidate (policy.zip, VecNormalize statistics, policy.onnx)
# 3. the envelope protocol, 100 episodes per group, for the candidate (seeds 0-99 and 1000-1099)
#    and the scripted walker, and where each fell (scripts/envelope_failures.py, failures.md)
# 4. 20 seeded 20 s episodes through the process boundary, in lockstep and in real time
#    (SCHED_FIFO 80 where permitted: wbc/deploy/realtime.py), figures in deploy_*.json
# 5. the terrain filmstrip with the candidate (docs/terrain.png is redrawn from it by hand)
# 6. the estimator's accuracy while the candidate walks (benchmarks/estimation.py), on the
#    env's defaults (its terrain mixture and pushes) and on flat ground, in estimation*.txt
set -euo pipefail
RUN=$(realpath "${1:?usage: finish_retrain.sh RUN_DIR [ENV_ID]}")
EPISODES=${EPISODES:-100}
DEPLOY_EPISODES=${DEPLOY_EPISODES:-20}
DEPLOY_SECONDS=${DEPLOY_SECONDS:-20}
ESTIMATION_EPISODES=${ESTIMATION_EPISODES:-30}
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-.venv/bin/python}
ENV_ID=${2:-$("$PYTHON" -c 'import sys
from pathlib import Path
from bonnie_env.versions import trained_on
print(trained_on(Path(sys.argv[1])))' "$RUN")}
OUT="$RUN/finish"
mkdir -p "$OUT"
log() { echo "finish: $*" | tee -a "$OUT/finish.log"; }
trap 'log "failed (exit $?) in: $BASH_COMMAND; see $OUT/*.log"' ERR
step() {  # step NAME OUTPUT COMMAND...: run COMMAND unless OUTPUT exists; output to NAME.log
    local name=$1 done_file=$2
    shift 2
    if [[ -e "$done_file" ]]; then log "$name: done before ($done_file)"; return; fi
    log "$name: $* ($(date -u +%FT%TZ))"
    local began=$SECONDS
    "$@" > "$OUT/$name.log" 2>&1
    log "$name: finished in $((SECONDS - began)) s"
}
boundary() {  # boundary JSON [ARGS...]: exit 1 (an episode ended in damping) is a figure here
    local json=$1 rc=0
    shift
    "$PYTHON" -m train deploy --onnx "$OUT/candidate/policy.onnx" \
        --episodes "$DEPLOY_EPISODES" --seconds "$DEPLOY_SECONDS" --json "$json.part" "$@" || rc=$?
    if [[ $rc -gt 1 || ! -e "$json.part" ]]; then return "$((rc > 1 ? rc : 2))"; fi
    mv "$json.part" "$json"
}
into() {  # into FILE COMMAND...: COMMAND's output kept in FILE only when it succeeds
    local file=$1
    shift
    "$@" > "$file.part"
    mv "$file.part" "$file"
}

step select "$RUN/select/selection.json" \
    "$PYTHON" -m train select --run "$RUN" --last 4 --episodes "$EPISODES" --workers 2
step ship "$OUT/candidate/policy.onnx" \
    "$PYTHON" -m train ship --run-dir "$RUN" --out "$OUT/candidate"
step protocol_policy "$OUT/protocol_policy.json" \
    "$PYTHON" -m train eval --onnx "$OUT/candidate/policy.onnx" --env "$ENV_ID" \
    --protocol envelope --episodes "$EPISODES" --workers 2 --out "$OUT/protocol_policy.json"
# The same groups on the next hundred seeds: a target met on one block of seeds and missed on
# the next is met at its edge, not with margin.
step protocol_policy_seed1000 "$OUT/protocol_policy_seed1000.json" \
    "$PYTHON" -m train eval --onnx "$OUT/candidate/policy.onnx" --env "$ENV_ID" \
    --protocol envelope --episodes "$EPISODES" --seed 1000 --workers 2 \
    --out "$OUT/protocol_policy_seed1000.json"
step protocol_scripted "$OUT/protocol_scripted.json" \
    "$PYTHON" -m train eval --scripted walk --env "$ENV_ID" \
    --protocol envelope --episodes "$EPISODES" --workers 2 --out "$OUT/protocol_scripted.json"
step failures "$OUT/failures.md" into "$OUT/failures.md" \
    "$PYTHON" scripts/envelope_failures.py "$OUT/protocol_policy.json" "$OUT/protocol_scripted.json"
step deploy_lockstep "$OUT/deploy_lockstep.json" boundary "$OUT/deploy_lockstep.json" --lockstep
step deploy_realtime "$OUT/deploy_realtime.json" boundary "$OUT/deploy_realtime.json" \
    --rt-priority 80
step filmstrip "$OUT/terrain.png" \
    "$PYTHON" scripts/terrain_filmstrip.py --onnx "$OUT/candidate/policy.onnx" \
    --out "$OUT/terrain.png"
estimation=("$PYTHON" benchmarks/estimation.py --policy "$OUT/candidate" \
    --episodes "$ESTIMATION_EPISODES")
step estimation "$OUT/estimation.txt" into "$OUT/estimation.txt" "${estimation[@]}"
step estimation_flat "$OUT/estimation_flat.txt" into "$OUT/estimation_flat.txt" \
    "${estimation[@]}" --flat
log "all done: tables in $OUT/protocol_*.json, boundary runs in $OUT/deploy_*.json"
