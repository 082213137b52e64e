#!/usr/bin/env bash
# Issue 24: the released profile's background lanes, resumable across sessions (studies/released/README.md).
#   studies/released/lane.sh LANE          start, or resume after a kill or on a fresh machine
#   studies/released/lane.sh LANE --save   copy the lane's progress into studies/released/progress/ (config,
#                                          log, checkpoint, first and last policy, train.out) to commit
# A lane is a queue of studies/released/experiments.py experiments, one process on one core (--threads 1):
#   ablate   the ablations of the released single goal (ablate.sh)
#   run      the quad's released profile, then the car's five-goal population (run.sh)
#   ablate2  a second ablation lane: the BRS group's (ablate_brs, on its own since session 13), then the init item
#            split by network, beside the other two where a core is free (since session 15; "brs" before)
#   guards   issue 24's KL-stop guard on Car-v0 at the protocol budget, from studies/car/experiments.py
#            (since session 16): whether a KL stop stops the grid's late collapses
#   guards2  the step-size guard (lr 1e-4) at the same budget, in a process of its own since session 17, so that
#            the two guards take both cores once the ablations end
#   seeds    the full profile on seeds 5-9 (since session 17), with the worktree's code but main's experiments.py,
#            where that experiment is defined (main's barc_bench is 0914d0e's but for a refactor of runner.py; a
#            resume refuses a changed trajectory config, so later edits of main cannot change the run)
# NAMES="a b" replaces a lane's queue. All lanes run the code of commit $COMMIT from one detached worktree with
# its own venv, so that main's later changes cannot change them mid-run. Before training, a lane retrains the
# first outer iteration of the five published barc_released records with that code (barc-bench verify
# --retrain 1, on the CPU type that trained them): the experiments begun under older commits (68cead3,
# f8e4b0a, 095f9f3, 0df5d8f, c59c1b5, 3e44b8e) resume only if the code still gives their rows bit for bit.
# VERIFY=0 skips that check: only for a lane resumed from the same worktree on the machine whose last lane start
# passed it.
set -eu
LANE=${1:?usage: studies/released/lane.sh ablate|run|ablate2|guards|guards2|seeds [--save]}
SCRIPT=studies/released/experiments.py
REPO=$(cd "$(dirname "$0")/../.." && pwd)
case "$LANE" in
    # the env group (a row of the item table) before the PPO group's single items; ablate_ppo last: its verdict
    # is in (0 of 5). Each experiment is in one lane's queue only: a second process on its seeds fails their
    # folder locks, and a failure stops a lane.
    ablate) QUEUE="ablate_loop ablate_sampler ablate_ppo_adam ablate_env ablate_ppo_timeouts ablate_ppo_envs ablate_ppo" ;;
    run) QUEUE="quad_released barc_released_goals" ;;
    # the BRS group, then the init item split by network (ablate_ppo_init_policy, _critic)
    ablate2) QUEUE="ablate_brs ablate_ppo_init_policy ablate_ppo_init_critic" ;;
    guards) QUEUE="barc_target_kl_protocol"; SCRIPT=studies/car/experiments.py ;;
    guards2) QUEUE="barc_lr_1e-4_protocol"; SCRIPT=studies/car/experiments.py ;;
    seeds) QUEUE="barc_released_seeds_5_9"; SCRIPT="$REPO/studies/released/experiments.py" ;;
    *) echo "unknown lane '$LANE'; choose ablate, run, ablate2, guards, guards2 or seeds" >&2; exit 2 ;;
esac
NAMES=${NAMES:-$QUEUE}
COMMIT=0914d0e
CODE=${CODE:-/work/released-code-$COMMIT}
ROOT=${ROOT:-/work/runs/released}
PROGRESS="$REPO/studies/released/progress"
if [ "${2:-}" = "--save" ]; then
    for name in $NAMES; do
        [ -d "$ROOT/$name" ] || continue
        mkdir -p "$PROGRESS/$name"
        # the population's output: its round lines are the only record of rounds before a33e8ee's checkpoints
        [ -f "$ROOT/$name/train.out" ] && cp "$ROOT/$name/train.out" "$PROGRESS/$name/train.out"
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
for name in $NAMES; do   # a fresh machine: continue from the committed progress
    if [ -d "$PROGRESS/$name" ] && [ ! -d "$ROOT/$name" ]; then cp -r "$PROGRESS/$name" "$ROOT/"; fi
done
PID="$ROOT/$LANE.pid"
if [ -f "$PID" ] && kill -0 "$(cat "$PID")" 2>/dev/null; then
    echo "lane $LANE already running: pid $(cat "$PID")" >&2; exit 1
fi
export PYTHONPATH="$CODE" OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MUJOCO_GL=egl
cd "$CODE"
CHECK=".venv/bin/barc-bench verify leaderboard/results/CarReleased.jsonl --retrain 1 &&"
[ "${VERIFY:-1}" = 0 ] && CHECK="echo 'verify skipped (VERIFY=0)' &&"
setsid nohup nice -n "${NICE:-0}" bash -c "
  $CHECK
  .venv/bin/python $SCRIPT run --root '$ROOT' --only $NAMES" \
    >> "$ROOT/$LANE.out" 2>&1 < /dev/null &
echo $! > "$PID"
echo "lane $LANE started: pid $(cat "$PID"); queue log $ROOT/$LANE.out; runs $ROOT/<name>/seed<k>/log.jsonl"
