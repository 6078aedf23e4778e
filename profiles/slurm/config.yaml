# snakemake --profile profiles/slurm : every job submitted to SLURM through
# snakemake-executor-plugin-slurm. Each rule's threads, resources.mem_mb and
# resources.runtime (minutes) become the job's --cpus-per-task, --mem and --time.
# Set your account and partition below or with --default-resources.
executor: slurm
jobs: 50
latency-wait: 60
rerun-incomplete: true
keep-going: true
retries: 1
default-resources:
  slurm_partition: ""
  slurm_account: ""
  mem_mb: 4000
  runtime: 60
set-resources:
  scene_colmap:
    cpus_per_task: 8
