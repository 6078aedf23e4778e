# snakemake --profile profiles/local : one machine, as the README's demo runs.
cores: 2
resources:
  mem_mb: 20000
rerun-incomplete: true
keep-going: true
printshellcmds: true
