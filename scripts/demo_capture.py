"""Rule demo_capture: generate the built-in demo capture."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)
import logging

from capture4d.demo.capture import DemoSettings, generate
from capture4d.logs import run_stage


def main():
    s = snakemake.params.settings
    settings = DemoSettings(
        scene=s["scene"],
        sequence=s["sequence"],
        seed=s["seed"],
        scan_frames=s["scan_frames"],
        duration_s=s["duration_s"],
        phone_format=s["phone_format"],
        scenes=s["scenes"],
        sequences=s["sequences"],
        workers=snakemake.threads,
    )
    summary = generate(snakemake.params.data_root, snakemake.params.truth_root, settings)
    logging.getLogger("capture4d").info("demo capture: %s", summary)


run_stage(snakemake.log[0], main)
