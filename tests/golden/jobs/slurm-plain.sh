#!/bin/bash
#SBATCH --job-name=campaign-camp
#SBATCH --array=0-1,3
#SBATCH --nodes=1
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=1
#SBATCH --chdir=/scratch/sand/camp
#SBATCH --output=/scratch/sand/camp/jobs/logs/%A_%a.out
#SBATCH --error=/scratch/sand/camp/jobs/logs/%A_%a.err
# campaign job script 1 for /scratch/sand/camp
# written by campaign VERSION: 3 task(s), one per run (task index = manifest row)
#   task 0: a0.30mm_r0
#   task 1: a0.39mm_r0
#   task 3: a0.60mm_r0
set -eo pipefail
set -u
TASK_INDEX="${SLURM_ARRAY_TASK_ID:?not inside a SLURM array task; submit with campaign submit}"
# the run each task was submitted for: the runner finds it by id even if a re-plan moved its row
case "${TASK_INDEX}" in
  0) RUN_ID=a0.30mm_r0 ;;
  1) RUN_ID=a0.39mm_r0 ;;
  3) RUN_ID=a0.60mm_r0 ;;
  *) echo "campaign: task ${TASK_INDEX} is not part of this submission" >&2; exit 2 ;;
esac
echo "campaign: task ${TASK_INDEX} (${RUN_ID}) of /scratch/sand/camp on $(hostname) at $(date -Is)"
exec /opt/venv/bin/campaign run /scratch/sand/camp --ranks 1 --retry-failed --task-index "${TASK_INDEX}" --expect-run-id "${RUN_ID}"
