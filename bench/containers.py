"""A rule's script in its container image against the host: scene_colmap in the scene image.

  ./run python bench/containers.py [--workdir DIR] [--scene demo] [--image localhost/capture4d/scene:0.1.0]

Build the image first (containers/build.sh scene); PODMAN_OPTS as for build.sh. WORKDIR is a finished run (the
checkout's demo by default): its results/<scene>/scene/frames.json and the scan it names
are the input. scripts/scene_colmap.py runs twice, on the host (this environment) and in
the image (podman, with the checkout and WORKDIR mounted at the same paths), each given
the `snakemake` object the rule would give it (input, output, params, threads, log), into
two fresh folders; the figures of both models and their differences are printed.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pycolmap
from scipy.spatial import cKDTree

from _common import ROOT, checkout_config, print_table
from capture4d.settings import SceneColmap, as_params, from_config

# Runs scripts/<rule>.py as Snakemake's script directive would: `snakemake` in its globals.
DRIVER = """
import json, runpy, sys
from types import SimpleNamespace as NS
a = json.loads(sys.argv[1])
sys.path.insert(0, a["scripts"])
snakemake = NS(input=NS(**a["input"]), output=NS(**a["output"]), params=NS(**a["params"]), threads=a["threads"],
               wildcards=NS(**a["wildcards"]), log=[a["log"]])
runpy.run_path(a["script"], init_globals={"snakemake": snakemake}, run_name="__main__")
"""


def run(prefix: list[str], workdir: Path, out: Path, scene: str, threads: int) -> float:
    config = checkout_config(workdir / "config.yaml" if (workdir / "config.yaml").is_file() else ROOT / "config.yaml")
    args = {
        "scripts": str(ROOT / "scripts"),
        "script": str(ROOT / "scripts/scene_colmap.py"),
        "threads": threads,
        "input": {"frames": f"results/{scene}/scene/frames.json"},
        "output": {
            "model": str(out / "sparse"),
            "database": str(out / "database.db"),
            "stats": str(out / "colmap.json"),
        },
        "params": {"settings": as_params(from_config(SceneColmap, config))},  # the rule's one param
        "wildcards": {"scene": scene},
        "log": str(out / "scene_colmap.log"),
    }
    start = time.perf_counter()
    result = subprocess.run([*prefix, "-c", DRIVER, json.dumps(args)], cwd=workdir, capture_output=True, text=True)
    if result.returncode != 0:
        log = out / "scene_colmap.log"  # not there when the script never started (podman failed)
        sys.exit(f"{prefix[0]}: {result.stderr[-3000:]}\n{log.read_text()[-3000:] if log.is_file() else ''}")
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workdir", type=Path, default=ROOT)
    parser.add_argument("--scene", default="demo")
    parser.add_argument("--image", default="localhost/capture4d/scene:0.1.0")
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    workdir = args.workdir.resolve()
    with tempfile.TemporaryDirectory(prefix="capture4d_container_", dir=workdir) as tmp:
        host_out, image_out = Path(tmp, "host"), Path(tmp, "image")
        host_out.mkdir()
        image_out.mkdir()
        mounts = [f"--volume={path}:{path}" for path in sorted({str(ROOT), str(workdir)})]
        # PODMAN_OPTS as for containers/build.sh (README: what this machine needs).
        podman = [
            "podman",
            "run",
            "--rm",
            *os.environ.get("PODMAN_OPTS", "").split(),
            "--network=none",
            *mounts,
            f"--workdir={workdir}",
            args.image,
            "python",
        ]
        host_s = run([sys.executable], workdir, host_out, args.scene, args.threads)
        image_s = run(podman, workdir, image_out, args.scene, args.threads)
        models = [pycolmap.Reconstruction(str(out / "sparse")) for out in (host_out, image_out)]
        stats = [json.loads((out / "colmap.json").read_text()) for out in (host_out, image_out)]
        rows = [("seconds", f"{host_s:.1f}", f"{image_s:.1f}")]
        rows += [(key, stats[0][key], stats[1][key]) for key in stats[0] if not isinstance(stats[0][key], (dict, list))]
        rows.append(
            (
                "images / points",
                f"{models[0].num_images()} / {models[0].num_points3D()}",
                f"{models[1].num_images()} / {models[1].num_points3D()}",
            )
        )
        same_files = all(
            (host_out / "sparse" / name).read_bytes() == (image_out / "sparse" / name).read_bytes()
            for name in ("cameras.bin", "images.bin", "points3D.bin")
        )
        rows.append(("sparse/*.bin byte for byte", "", "equal" if same_files else "differ"))
        if not same_files and models[0].num_points3D() and models[1].num_points3D():
            a = np.array([p.xyz for p in models[0].points3D.values()])
            b = np.array([p.xyz for p in models[1].points3D.values()])
            distance_mm = 1000 * cKDTree(a).query(b)[0]
            rows.append(
                (
                    "points: nearest host point, median / max (mm)",
                    "",
                    f"{np.median(distance_mm):.3f} / {distance_mm.max():.3f}",
                )
            )
    print_table(f"scene_colmap on {workdir}/results/{args.scene}/scene/frames.json", ("", "host", args.image), rows)


if __name__ == "__main__":
    main()
