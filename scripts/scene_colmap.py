"""Rule scene_colmap: the sparse model in the scan's world, in COLMAP's binary format."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)
import logging
import shutil
import tempfile
from pathlib import Path

from capture4d.io import atomic_dir, atomic_path, read_json, write_json
from capture4d.logs import run_stage
from capture4d.scene.colmap import extract_and_match, model_statistics, triangulate_known_poses
from capture4d.scene.frames import scan_from_json


def main():
    p = snakemake.params
    scan = scan_from_json(read_json(snakemake.input.frames))
    model_dir = Path(snakemake.output.model)
    with tempfile.TemporaryDirectory(dir=model_dir.parent, prefix=".colmap.") as work:
        work = Path(work)
        database = work / "database.db"
        extract_and_match(
            scan,
            database,
            p.matcher,
            p.max_features,
            p.sequential_overlap,
            snakemake.threads,
            p.min_overlap,
            snakemake.wildcards.scene,
        )
        model = triangulate_known_poses(scan, database, work / "triangulated", snakemake.threads)
        stats = model_statistics(model, p.min_points_per_image)
        logging.getLogger("capture4d").info("scene %s: %s", snakemake.wildcards.scene, stats)
        with atomic_dir(model_dir) as staged:
            model.write_binary(str(staged))
        with atomic_path(snakemake.output.database) as tmp:
            shutil.copyfile(database, tmp)
    write_json(snakemake.output.stats, stats)


run_stage(snakemake.log[0], main)
