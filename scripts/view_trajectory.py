"""Rule view_trajectory: one upright-camera pose per frame in the phone's own world."""

from _checkout import settings  # first: puts this checkout's package on the path, sizes the thread pools

from capture4d.logs import run_stage
from capture4d.settings import ViewTrajectory
from capture4d.views.stages.view_trajectory import view_trajectory

i, o, w = snakemake.input, snakemake.output, snakemake.wildcards
run_stage(
    snakemake.log[0],
    lambda: view_trajectory(
        i.view, i.trajectory, (o.poses, o.report), settings(ViewTrajectory), (w.scene, w.sequence, w.view)
    ),
)
