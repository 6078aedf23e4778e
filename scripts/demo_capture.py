"""Rule demo_capture: generate the built-in demo capture."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)
import logging

from capture4d.logs import limit_threads, run_stage

# The rule's threads are processes that render side by side (capture4d.demo.render.RenderPool),
# each on one thread: GNU OpenMP's thread pool does not survive a fork (a forked worker hangs in
# its first ray cast), and with one thread it never starts. Set before numpy, torch and Open3D load.
limit_threads(1)

from capture4d.demo.capture import DemoSettings, generate  # noqa: E402  (after the threads are set)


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
