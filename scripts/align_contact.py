"""Rule align_contact: body and cameras moved together so the feet meet the contact markers."""

from _checkout import settings  # first: puts this checkout's package on the path

from capture4d.human.align_contact import ContactSettings, align_contact, read_scene_markers
from capture4d.logs import run_stage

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
        settings(ContactSettings),
        where=f"{p.sheet} (scene {w.scene!r}, sequence {w.sequence!r})",
    ),
)
