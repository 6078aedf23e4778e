"""Rule check_recording: both phones' recording folders are complete and readable."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)
import logging

from capture4d.io import write_json
from capture4d.logs import run_stage
from capture4d.views.recording import check_recording


def main():
    w = snakemake.wildcards
    summary = {view: check_recording(folder, w.scene, w.sequence) for view, folder in snakemake.params.folders.items()}
    logging.getLogger("capture4d").info("%s/%s: recording %s", w.scene, w.sequence, summary)
    write_json(snakemake.output[0], summary)


run_stage(snakemake.log[0], main)
