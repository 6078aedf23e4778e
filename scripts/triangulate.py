"""Rule triangulate: 3D keypoints per synchronised frame in the scene world."""

from _checkout import settings  # first: puts this checkout's package on the path, sizes the thread pools

from capture4d.human.stages.triangulate import triangulate
from capture4d.logs import run_stage
from capture4d.settings import Triangulate

i, w = snakemake.input, snakemake.wildcards
run_stage(
    snakemake.log[0],
    lambda: triangulate(
        i.keypoints, i.cameras, i.sync, snakemake.output[0], settings(Triangulate), where=f"{w.scene}/{w.sequence}"
    ),
)
