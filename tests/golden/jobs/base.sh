#!/bin/bash
# campaign job script 1 for /scratch/sand/camp
# written by campaign VERSION: 2 task(s), one per run (task index = manifest row)
#   task 0: a0.30mm_r0
#   task 2: a0.50mm_r0
set -eo pipefail
set -u
TASK_INDEX="${1:?usage: $0 TASK_INDEX (a 0-based manifest row)}"
echo "campaign: task ${TASK_INDEX} of /scratch/sand/camp on $(hostname) at $(date -Is)"
exec /opt/venv/bin/campaign run /scratch/sand/camp --ranks 1 --retry-failed --task-index "${TASK_INDEX}"
