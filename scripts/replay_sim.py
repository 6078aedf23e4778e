"""Rule replay_sim: the clip replayed in MuJoCo in its scene, with rewards, penetration and contacts."""

from _checkout import settings  # first: puts this checkout's package on the path, sizes the thread pools

from capture4d.logs import run_stage
from capture4d.settings import ReplaySim
from capture4d.sim.stages.replay_sim import ExportedClip, replay_sim

i, o, w = snakemake.input, snakemake.output, snakemake.wildcards
run_stage(
    snakemake.log[0],
    lambda: replay_sim(
        ExportedClip(i.qpos, i.plan, i.humanoid, i.scene, i.heightmap),
        settings(ReplaySim),
        o.frames,
        o.report,
        where=f"{w.scene}/{w.sequence}",
    ),
)
