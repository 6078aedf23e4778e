# The scene branch, once per scene: scan frames -> sparse model, TSDF mesh, simplified mesh, height map.


rule scene_frames:
    """Read the scan (canonical or nerfstudio layout) into the canonical frame index."""
    input:
        manifest=scan_manifest,
    output:
        "results/{scene}/scene/frames.json",
    params:
        folder=lambda w: f"{DATA}/{w.scene}/scene",
    log:
        "logs/{scene}/scene_frames.log",
    benchmark:
        "benchmarks/{scene}/scene_frames.tsv"
    group: "scan"
    threads: 1
    resources:
        mem_mb=scaled(500),
        runtime=scaled(5),
    conda:
        "../envs/scene.yaml"
    container:
        CONTAINER.format("scene")
    script:
        "../scripts/scene_frames.py"


rule scene_colmap:
    """SIFT, matching, and triangulation with the scan's poses held fixed (pycolmap)."""
    input:
        frames="results/{scene}/scene/frames.json",
    output:
        model=directory("results/{scene}/scene/sparse"),
        database="results/{scene}/scene/database.db",
        stats="results/{scene}/scene/colmap.json",
    params:
        **config["scene"]["colmap"],
    log:
        "logs/{scene}/scene_colmap.log",
    benchmark:
        "benchmarks/{scene}/scene_colmap.tsv"
    threads: 2
    resources:
        mem_mb=scaled(2000),
        runtime=scaled(60),
    conda:
        "../envs/scene.yaml"
    container:
        CONTAINER.format("scene")
    script:
        "../scripts/scene_colmap.py"


rule scene_tsdf:
    """TSDF fusion of every depth frame at its pose (Open3D) into the raw mesh."""
    input:
        frames="results/{scene}/scene/frames.json",
        sheet=config["sequences"],
    output:
        "results/{scene}/scene/mesh_raw.ply",
    params:
        **config["scene"]["tsdf"],
    log:
        "logs/{scene}/scene_tsdf.log",
    benchmark:
        "benchmarks/{scene}/scene_tsdf.tsv"
    threads: 1
    resources:
        mem_mb=scaled(4000),
        runtime=scaled(30),
    conda:
        "../envs/scene.yaml"
    container:
        CONTAINER.format("scene")
    script:
        "../scripts/scene_tsdf.py"


rule scene_mesh:
    """Clean-up and quadric decimation (pymeshlab); the height map for contact and simulators."""
    input:
        "results/{scene}/scene/mesh_raw.ply",
    output:
        mesh="results/{scene}/scene/mesh.ply",
        heightmap="results/{scene}/scene/heightmap.npz",
        stats="results/{scene}/scene/mesh.json",
    params:
        mesh=config["scene"]["mesh"],
        heightmap=config["scene"]["heightmap"],
    log:
        "logs/{scene}/scene_mesh.log",
    benchmark:
        "benchmarks/{scene}/scene_mesh.tsv"
    threads: 1
    resources:
        mem_mb=scaled(4000),
        runtime=scaled(30),
    conda:
        "../envs/scene.yaml"
    container:
        CONTAINER.format("scene")
    script:
        "../scripts/scene_mesh.py"


rule scene_markers:
    """ArUco contact markers detected in the scan's images and triangulated at its poses."""
    input:
        frames="results/{scene}/scene/frames.json",
    output:
        "results/{scene}/scene/markers.tsv",
    params:
        **config["scene"]["markers"],
    log:
        "logs/{scene}/scene_markers.log",
    benchmark:
        "benchmarks/{scene}/scene_markers.tsv"
    group: "scan"
    threads: 1
    resources:
        mem_mb=scaled(1000),
        runtime=scaled(10),
    conda:
        "../envs/scene.yaml"
    container:
        CONTAINER.format("scene")
    script:
        "../scripts/scene_markers.py"


rule scene_eval:
    """Mesh accuracy against the ground-truth room, and the sparse model's figures."""
    input:
        unpack(truth_marker_inputs),
        mesh="results/{scene}/scene/mesh.ply",
        mesh_raw="results/{scene}/scene/mesh_raw.ply",
        colmap="results/{scene}/scene/colmap.json",
        frames="results/{scene}/scene/frames.json",
        sheet=config["sequences"],
        truth=f"{TRUTH}/{{scene}}/scene_mesh.ply",
    output:
        "results/{scene}/scene/eval.json",
    params:
        samples=config["scene"]["eval"]["samples"],
        tsdf=config["scene"]["tsdf"],
    log:
        "logs/{scene}/scene_eval.log",
    benchmark:
        "benchmarks/{scene}/scene_eval.tsv"
    threads: 2
    resources:
        mem_mb=scaled(2000),
        runtime=scaled(15),
    conda:
        "../envs/scene.yaml"
    container:
        CONTAINER.format("scene")
    script:
        "../scripts/scene_eval.py"
