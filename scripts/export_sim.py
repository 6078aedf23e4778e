"""Rule export_sim: the sequence for simulators — humanoid MJCF, motion clips, skill plan."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)

from capture4d.logs import run_stage
from capture4d.sim.export_sequence import SimExports, export_sequence

i, o, p, w = snakemake.input, snakemake.output, snakemake.params, snakemake.wildcards
run_stage(
    snakemake.log[0],
    lambda: export_sequence(
        i.body,
        i.sync,
        i.heightmap,
        p.skills,
        SimExports(o.humanoid, o.qpos, o.amass, o.phc, o.plan),
        (p.humanoid, p.body_model),
        (p.sheet, w.scene, w.sequence),
    ),
)
