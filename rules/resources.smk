# The jobs' memory (mem_mb, MB) and time limit (runtime, minutes), for the local scheduler
# (--resources mem_mb=...) and a cluster's (profiles/slurm): the demo's measured peak memory and
# time (benchmarks/) with headroom; a job after sync_views that holds every frame of its sequence grows
# with the frames of its sync.json input (a group's later members cannot: their inputs do
# not exist when the group is submitted). Both are multiplied by the attempt, so a job killed
# for memory or time is resubmitted (--retries) with twice, then three times as much.
import json

# Job order on a few cores (Snakemake runs the ready job of highest priority first). CHAIN: the
# jobs the body waits for, from the scan and the views' detections through the cameras, the
# scene's height map and markers, sync, triangulation and fit to the alignment, its evaluation
# and the overlay; on 2 cores the demo's run is about as long as this chain. COLLIDERS: the
# scene's long single-core CoACD job and its mesh check (scene_eval, which once ran alone at the
# end), beside the chain once it has a free core. The rest (reports, simulator exports) fill the gaps.
PRIORITY_CHAIN = 20
PRIORITY_COLLIDERS = 10


def sequence_frames(input):
    return json.loads(Path(input.sync).read_text())["frames"]


def scaled(base, per_frame=0):
    """base, plus per_frame for each synchronised frame of the job's sequence (input sync), times the attempt."""
    if per_frame:
        resource = lambda wildcards, input, attempt: int((base + per_frame * sequence_frames(input)) * attempt)
    else:
        resource = lambda wildcards, attempt: int(base * attempt)
    return resource

