# snakemake --profile profiles/slurm : every job submitted to SLURM with sbatch, through
# snakemake-executor-plugin-slurm (each group of a sequence's short rules is one job).
#
# Before the first run replace the two placeholders under default-resources:
#   YOUR_PARTITION   a partition of your cluster (`sinfo -s` lists them)
#   YOUR_ACCOUNT     your account (`sacctmgr show associations user=$USER format=account`);
#                    delete the line on a cluster without accounts
# A job's CPUs are its rule's threads (`threads:` in rules/, or set-threads below; no
# cpus_per_task, which would override them): set-threads raises only a rule whose code runs on
# more cores than its local `threads:` (bench/results/2026-12-24-environments.md). Its memory
# and time limit are the rule's resources mem_mb and runtime
# (rules/resources.smk: from the demo's benchmarks/, growing with the sequence's frames)
# times the attempt: a job killed for memory or time is resubmitted with twice as much
# (retries), then three times.
# fit_body asks for one GPU (resource gpu, sbatch --gpus) when config fit.device is cuda;
# on a cluster whose GPUs are in their own partition, uncomment its partition below.
executor: slurm
jobs: 100                       # jobs queued or running at once
latency-wait: 60                # seconds for a shared file system to show a job's outputs
rerun-incomplete: true
keep-going: true
retries: 2
default-resources:               # (every rule has its own mem_mb and runtime)
  slurm_partition: "YOUR_PARTITION"   # placeholder: replace (see above)
  slurm_account: "YOUR_ACCOUNT"       # placeholder: replace or delete (see above)
  # Not sent to SLURM; a constant instead of Snakemake's default (twice the inputs' size)
  # spares planning a stat of every input of every job.
  disk_mb: 1000
# Not raised, since given two threads each ran on one core (the tiny capture): register_views
# (SIFT and matching frame by frame), fit_body (the LM fit's banded solve is serial) and
# overlay_video (frames drawn one at a time, its x264 encoder included).
set-threads:
  scene_colmap: 8               # COLMAP's SIFT extraction, matching and triangulation run on the job's threads
# set-resources:
#   fit_body:
#     slurm_partition: "YOUR_GPU_PARTITION"   # placeholder, for fit.device: cuda
#
# A cluster without slurmdbd (sacct has no job states to report): query squeue instead,
# with MinJobAge in its slurm.conf at least 120 s, so finished jobs stay visible to it:
# slurm-status-command: squeue
