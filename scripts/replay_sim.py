"""Rule replay_sim: the exported clip replayed in MuJoCo, with the policy's rewards and observations."""

from _checkout import settings  # first: puts this checkout's package on the path

from capture4d.logs import run_stage
from capture4d.sim.replay_sequence import ExportedClip, ReplaySettings, replay_sequence

i, o, w = snakemake.input, snakemake.output, snakemake.wildcards
run_stage(
    snakemake.log[0],
    lambda: replay_sequence(
        ExportedClip(i.qpos, i.plan, i.humanoid, i.scene, i.heightmap),
        settings(ReplaySettings),
        o.frames,
        o.report,
        where=f"{w.scene}/{w.sequence}",
    ),
)
