"""Rule register_views: frames into the scene's sparse model; the phone trajectory fitted to them,
a camera per raw frame of the view (synchronisation comes after, from these cameras too)."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)
from dataclasses import fields

from capture4d.io import write_json, write_npz
from capture4d.logs import run_stage
from capture4d.views.register import RegisterSettings, register_view


def main():
    i, p, w = snakemake.input, snakemake.params, snakemake.wildcards
    settings = RegisterSettings(**{f.name: getattr(p, f.name) for f in fields(RegisterSettings)})
    view_files = {key: i[key] for key in ("frames", "view", "trajectory", "keypoints")}
    fit, report = register_view(
        (i.model, i.database), view_files, settings, snakemake.threads, (w.scene, w.sequence, w.view)
    )
    write_npz(snakemake.output.fit, **fit)
    write_json(snakemake.output.report, report)


run_stage(snakemake.log[0], main)
