#!/usr/bin/env bash
# Issue 24: the ablations of the released profile (studies/released/experiments.py ABLATIONS), resumable:
#   studies/released/ablate.sh          start, or resume after a kill or on a fresh machine
#   studies/released/ablate.sh --save   copy progress into studies/released/progress/ before a session ends
# The lane "ablate" of studies/released/lane.sh, which says which commit it runs and how.
exec "$(dirname "$0")/lane.sh" ablate "$@"
