"""Rule align_contact: the body and both cameras moved onto the contact markers, or kept, with the report."""

from _checkout import settings  # first: puts this checkout's package on the path, sizes the thread pools

from capture4d.human.stages.align_contact import align_contact, read_scene_markers
from capture4d.logs import run_stage
from capture4d.settings import AlignContact

i, o, p, w = snakemake.input, snakemake.output, snakemake.params, snakemake.wildcards
run_stage(
    snakemake.log[0],
    lambda: align_contact(
        i.body,
        i.cameras,
        i.registrations,
        i.sync,
        read_scene_markers(w.scene, i.detected_markers, i.get("markers")),
        (o.body, o.cameras, o.report),
        settings(AlignContact),
        p.contacts,
        where=f"{p.sheet} (scene {w.scene!r}, sequence {w.sequence!r})",
    ),
)
