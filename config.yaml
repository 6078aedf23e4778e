# The default configuration: generate the built-in demo capture and run it end to end.
# Every key, its default and its meaning are in schemas/config.schema.yaml (and the docs'
# configuration reference); a key not set here takes its default. Override keys in your own
# file (--configfile my.yaml) or on the command line, a nested key as YAML under its
# top-level key: snakemake --cores 2 --config 'scene={tsdf: {voxel_m: 0.02}}'

data_root: data
sequences: data/sequences.tsv
markers: data/markers.tsv
truth_root: groundtruth
demo:
  enabled: true
