#!/usr/bin/env bash
# Issue 24: the released profile's protocol-budget runs (studies/released/experiments.py EXPERIMENTS), resumable:
#   studies/released/run.sh            start, or resume after a kill or on a fresh machine
#   studies/released/run.sh --save     copy progress into studies/released/progress/ before a session ends
#   1. quad_released        barc_bench/PlanarQuadReleased-v0, seeds 0-9, the quad's released profile
#   2. barc_released_goals  barc_bench/CarReleasedGoals-v0, seeds 0-4, the protocol's five goals
# (barc_released, the released single goal, finished in session 7 and is published.) The lane "run" of
# studies/released/lane.sh, which says which commit it runs and how.
exec "$(dirname "$0")/lane.sh" run "$@"
