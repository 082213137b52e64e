#!/usr/bin/env bash
# Issue 24: the released profile's car runs (studies/released/README.md), resumable across sessions.
#   studies/released/run.sh            start, or resume after a kill or on a fresh machine
#   studies/released/run.sh --save     copy the runs' progress (config, log, checkpoint, first/last policy)
#                                      into studies/released/progress/ to commit before a session ends
# The runs use the code of commit 095f9f3, from a detached worktree with its own venv (the ablations' own,
# studies/released/ablate.sh), so that main's later changes cannot change them mid-run. barc_released and the
# first iterations of barc_released_goals ran from 68cead3; 095f9f3 retrains barc_released's records bit for
# bit (verify --retrain 1, which ablate.sh runs first) and adds checkpoints between the rounds of a stage, so
# a stage that never passes no longer loses its rounds when a session ends. One core: --threads 1, one process.
#   1. barc_released        barc_bench/CarReleased-v0, seeds 0-4, the released single goal (finished)
#   2. barc_released_goals  barc_bench/CarReleasedGoals-v0, seeds 0-4, the protocol's five goals
set -eu
REPO=$(cd "$(dirname "$0")/../.." && pwd)
CODE=${CODE:-/work/ablation-code}
COMMIT=095f9f3
ROOT=${ROOT:-/work/runs/released}
PROGRESS="$REPO/studies/released/progress"
if [ "${1:-}" = "--save" ]; then
    for run in "$ROOT"/barc_released_goals/seed*; do
        [ -f "$run/checkpoint.pt" ] || continue
        dst="$PROGRESS/barc_released_goals/$(basename "$run")"
        mkdir -p "$dst/policies"
        cp "$run/config.json" "$run/checkpoint.pt" "$dst/"   # a stage in progress has a run-open checkpoint
        [ -f "$run/log.jsonl" ] && cp "$run/log.jsonl" "$dst/"
        rm -f "$dst"/policies/iter_*.pt
        kept=$(ls "$run"/policies/iter_*.pt 2>/dev/null | sed -n '1p;$p' | sort -u)
        [ -z "$kept" ] || cp $kept "$dst/policies/"
    done
    echo "saved into $PROGRESS"; exit 0
fi
if [ ! -d "$CODE" ]; then
    git -C "$REPO" worktree add --detach "$CODE" "$COMMIT"
    python3 -m venv "$CODE/.venv" && "$CODE/.venv/bin/pip" install -q -e "$CODE[dev]"
fi
if [ "$(git -C "$CODE" rev-parse --short=7 HEAD)" != "$COMMIT" ]; then echo "$CODE is not at $COMMIT" >&2; exit 1; fi
mkdir -p "$ROOT"
if [ -d "$PROGRESS/barc_released_goals" ] && [ ! -d "$ROOT/barc_released_goals" ]; then
    cp -r "$PROGRESS/barc_released_goals" "$ROOT/"   # a fresh machine: continue from the committed checkpoints
fi
if [ -f "$ROOT/run.pid" ] && kill -0 "$(cat "$ROOT/run.pid")" 2>/dev/null; then
    echo "already running: pid $(cat "$ROOT/run.pid")" >&2; exit 1
fi
export PYTHONPATH="$CODE" OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MUJOCO_GL=egl
cd "$CODE"
setsid nohup "$CODE/.venv/bin/python" studies/released/profile.py run --root "$ROOT" --only barc_released_goals \
    >> "$ROOT/run.out" 2>&1 < /dev/null &
echo $! > "$ROOT/run.pid"
echo "started pid $(cat "$ROOT/run.pid"); queue log $ROOT/run.out; logs $ROOT/barc_released_goals/seed<k>/log.jsonl"
