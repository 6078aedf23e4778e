"""Rule triangulate: 3D keypoints per synchronised frame in the scene world."""

from _checkout import settings  # first: puts this checkout's package on the path

from capture4d.human.triangulate import Settings
from capture4d.human.triangulate_sequence import triangulate_sequence
from capture4d.logs import run_stage

i, w = snakemake.input, snakemake.wildcards
run_stage(
    snakemake.log[0],
    lambda: triangulate_sequence(
        i.keypoints,
        i.cameras,
        i.sync,
        snakemake.output[0],
        settings(Settings),
        where=f"{w.scene}/{w.sequence}",
    ),
)
