"""Rule demo_capture: generate the built-in demo capture."""

from _checkout import settings  # first: puts this checkout's package on the path

from capture4d.logs import limit_threads, run_stage

# The rule's threads are processes that render side by side (capture4d.demo.render.RenderPool),
# each on one thread: GNU OpenMP's thread pool does not survive a fork (a forked worker hangs in
# its first ray cast), and with one thread it never starts. Set before numpy, torch and Open3D load.
limit_threads(1)

from capture4d.demo.stages.demo_capture import demo_capture  # noqa: E402  (after the threads are set)
from capture4d.settings import DemoCapture  # noqa: E402

p, o = snakemake.params, snakemake.output
run_stage(
    snakemake.log[0],
    lambda: demo_capture(
        (p.data_root, p.truth_root), (o.sequences, o.manifest), settings(DemoCapture), snakemake.threads, p.code
    ),
)
