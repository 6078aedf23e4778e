"""Rule export_sim: the humanoid MJCF, AMASS / PHC / qpos clips and the skill plan of a sequence."""

from _checkout import settings  # first: puts this checkout's package on the path, sizes the thread pools

from capture4d.logs import run_stage
from capture4d.settings import ExportSim
from capture4d.sim.stages.export_sim import SimExports, export_sim

i, o, p, w = snakemake.input, snakemake.output, snakemake.params, snakemake.wildcards
run_stage(
    snakemake.log[0],
    lambda: export_sim(
        i.body,
        i.sync,
        i.heightmap,
        p.skills,
        SimExports(o.humanoid, o.qpos, o.amass, o.phc, o.plan),
        settings(ExportSim),
        (p.sheet, w.scene, w.sequence),
    ),
)
