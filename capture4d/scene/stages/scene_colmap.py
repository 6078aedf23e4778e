"""Rule scene_colmap: SIFT, matching, and triangulation with the scan's poses held fixed
(pycolmap)."""

from __future__ import annotations

import logging
import shutil
import tempfile
from pathlib import Path

from ...io import atomic_dir, atomic_path, read_json, write_json
from ...settings import SceneColmap
from ..colmap import extract_and_match, model_statistics, triangulate_known_poses
from ..frames import scan_from_json

log = logging.getLogger("capture4d")


def scene_colmap(
    frames: str | Path,
    outputs: tuple[str | Path, str | Path, str | Path],
    s: SceneColmap,
    threads: int,
    scene: str,
) -> None:
    """The sparse model of the scan of ``frames`` (frames.json); ``outputs``: the model's folder,
    its database (database.db) and its figures (colmap.json). The work is done in a temporary
    folder beside the model's, each output put in place whole."""
    scan = scan_from_json(read_json(frames))
    model_dir = Path(outputs[0])
    with tempfile.TemporaryDirectory(dir=model_dir.parent, prefix=".colmap.") as tmp:
        work = Path(tmp)
        database = work / "database.db"
        extract_and_match(
            scan,
            database,
            s.matcher,
            s.max_features,
            s.sequential_overlap,
            threads,
            s.min_overlap,
            scene,
            s.first_octave,
        )
        model = triangulate_known_poses(scan, database, work / "triangulated", threads)
        stats = model_statistics(model, s.min_points_per_image)
        log.info("scene %s: %s", scene, stats)
        with atomic_dir(model_dir) as staged:
            model.write_binary(str(staged))
        with atomic_path(outputs[1]) as staged_database:
            shutil.copyfile(database, staged_database)
    write_json(outputs[2], stats)
