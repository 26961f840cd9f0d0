#!/bin/bash
# campaign job script 1 for /scratch/sand/camp
# written by campaign VERSION: 2 task(s), one per run (task index = manifest row)
#   task 0: a0.30mm_r0
#   task 2: a0.50mm_r0
set -eo pipefail
set -u
TASK_INDEX="${1:?usage: $0 TASK_INDEX (a 0-based manifest row)}"
# the run each task was submitted for: the runner finds it by id even if a re-plan moved its row
case "${TASK_INDEX}" in
  0) RUN_ID=a0.30mm_r0 ;;
  2) RUN_ID=a0.50mm_r0 ;;
  *) echo "campaign: task ${TASK_INDEX} is not part of this submission" >&2; exit 2 ;;
esac
echo "campaign: task ${TASK_INDEX} (${RUN_ID}) of /scratch/sand/camp on $(hostname) at $(date -Is)"
exec /opt/venv/bin/campaign run /scratch/sand/camp --ranks 1 --retry-failed --task-index "${TASK_INDEX}" --expect-run-id "${RUN_ID}"
