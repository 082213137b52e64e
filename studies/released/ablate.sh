#!/usr/bin/env bash
# Issue 24: the ablations of the released profile (studies/released/profile.py ABLATIONS), resumable.
#   studies/released/ablate.sh          start, or resume after a kill or on a fresh machine
#   studies/released/ablate.sh --save   copy progress into studies/released/progress/ before a session ends
# They run from a detached worktree of commit 095f9f3 with its own venv, one core. Before training, the
# worktree's code must reproduce the first outer iteration of a published barc_released seed bit for bit
# (barc-bench verify --retrain 1, on the CPU type that trained it), since barc_released ran from 68cead3.
# (ablate_ppo's first rounds ran from f8e4b0a; a33e8ee adds checkpoints between the rounds of a stage, so a
# stage that never passes no longer loses its rounds when a session ends.)
set -eu
REPO=$(cd "$(dirname "$0")/../.." && pwd)
CODE=${CODE:-/work/ablation-code}
COMMIT=095f9f3
ROOT=${ROOT:-/work/runs/released}
NAMES=${NAMES:-"ablate_ppo_init ablate_loop ablate_sampler ablate_ppo ablate_ppo_adam ablate_ppo_timeouts ablate_ppo_envs"}
PROGRESS="$REPO/studies/released/progress"
if [ "${1:-}" = "--save" ]; then
    for name in $NAMES; do
        [ -f "$ROOT/$name/train.out" ] || continue
        mkdir -p "$PROGRESS/$name"
        cp "$ROOT/$name/train.out" "$PROGRESS/$name/train.out"   # the rounds of stages without a checkpoint
        for run in "$ROOT"/$name/seed*; do
            [ -f "$run/checkpoint.pt" ] || continue
            dst="$PROGRESS/$name/$(basename "$run")"
            mkdir -p "$dst/policies"
            cp "$run/config.json" "$run/checkpoint.pt" "$dst/"   # a stage in progress has a run-open checkpoint
            [ -f "$run/log.jsonl" ] && cp "$run/log.jsonl" "$dst/"
            rm -f "$dst"/policies/iter_*.pt
            kept=$(ls "$run"/policies/iter_*.pt 2>/dev/null | sed -n '1p;$p' | sort -u)
            [ -z "$kept" ] || cp $kept "$dst/policies/"
        done
    done
    echo "saved into $PROGRESS"; exit 0
fi
if [ ! -d "$CODE" ]; then
    git -C "$REPO" worktree add --detach "$CODE" "$COMMIT"
    python3 -m venv "$CODE/.venv" && "$CODE/.venv/bin/pip" install -q -e "$CODE[dev]"
fi
if [ "$(git -C "$CODE" rev-parse --short=7 HEAD)" != "$COMMIT" ]; then echo "$CODE is not at $COMMIT" >&2; exit 1; fi
mkdir -p "$ROOT"
for name in $NAMES; do
    if [ -d "$PROGRESS/$name" ] && [ ! -d "$ROOT/$name" ]; then cp -r "$PROGRESS/$name" "$ROOT/"; fi
done
if [ -f "$ROOT/ablate.pid" ] && kill -0 "$(cat "$ROOT/ablate.pid")" 2>/dev/null; then
    echo "already running: pid $(cat "$ROOT/ablate.pid")" >&2; exit 1
fi
export PYTHONPATH="$CODE" OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MUJOCO_GL=egl
cd "$CODE"
setsid nohup bash -c "
  .venv/bin/barc-bench verify leaderboard/results/CarReleased.jsonl --retrain 1 &&
  .venv/bin/python studies/released/profile.py run --root '$ROOT' --only $NAMES" \
    >> "$ROOT/ablate.out" 2>&1 < /dev/null &
echo $! > "$ROOT/ablate.pid"
echo "started pid $(cat "$ROOT/ablate.pid"); log $ROOT/ablate.out; runs $ROOT/<name>/seed<k>/log.jsonl"
