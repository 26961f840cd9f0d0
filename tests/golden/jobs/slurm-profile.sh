#!/bin/bash
#SBATCH --job-name=campaign-camp
#SBATCH --array=1-3%2
#SBATCH --nodes=1
#SBATCH --ntasks=4
#SBATCH --cpus-per-task=1
#SBATCH --time=1-00:00:00
#SBATCH --partition=compute
#SBATCH --account=proj-granular
#SBATCH --chdir=/scratch/sand/camp
#SBATCH --output=/scratch/sand/camp/jobs/logs/%A_%a.out
#SBATCH --error=/scratch/sand/camp/jobs/logs/%A_%a.err
#SBATCH --qos=normal
#SBATCH --mem-per-cpu=2G
# campaign job script 3 for /scratch/sand/camp
# written by campaign VERSION: 3 task(s), one per run (task index = manifest row)
#   task 1: a0.39mm_r0
#   task 2: a0.50mm_r0
#   task 3: a0.60mm_r0
set -eo pipefail
# the cluster profile's modules (loaded before `set -u`: module scripts use unset variables)
command -v module >/dev/null 2>&1 || source /etc/profile >/dev/null 2>&1 || true
module load openmpi/4.1
module load liggghts/3.8
set -u
TASK_INDEX="${SLURM_ARRAY_TASK_ID:?not inside a SLURM array task; submit with campaign submit}"
# the run each task was submitted for: the runner finds it by id even if a re-plan moved its row
case "${TASK_INDEX}" in
  1) RUN_ID=a0.39mm_r0 ;;
  2) RUN_ID=a0.50mm_r0 ;;
  3) RUN_ID=a0.60mm_r0 ;;
  *) echo "campaign: task ${TASK_INDEX} is not part of this submission" >&2; exit 2 ;;
esac
echo "campaign: task ${TASK_INDEX} (${RUN_ID}) of /scratch/sand/camp on $(hostname) at $(date -Is)"
exec /opt/venv/bin/python -m cli.campaign run /scratch/sand/camp --ranks 4 --retry-failed --task-index "${TASK_INDEX}" --expect-run-id "${RUN_ID}"
