# In-the-wild 4D human-scene capture: the workflow. See README.md.
from snakemake.utils import min_version

min_version("9.0")


configfile: "config.yaml"


include: "rules/common.smk"
include: "rules/resources.smk"
include: "rules/demo.smk"
include: "rules/scene.smk"
include: "rules/views.smk"
include: "rules/keypoints.smk"
include: "rules/human.smk"
include: "rules/mono.smk"
include: "rules/sim.smk"
include: "rules/qc.smk"


rule all:
    default_target: True
    input:
        scene_targets(),
        sequence_targets(),
        QC_TARGETS,
        OVERLAY_TARGETS,

