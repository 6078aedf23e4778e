# The scene branch, once per scene: scan frames -> sparse model, TSDF mesh, simplified mesh, height map.


rule scene_frames:
    """Read the scan (canonical or nerfstudio layout) into the canonical frame index."""
    input:
        manifest=scan_manifest,
    output:
        "results/{scene}/scene/frames.json",
    params:
        folder=lambda w: f"{DATA}/{w.scene}/scene",
        code=code("scene_frames.py"),
    log:
        "logs/{scene}/scene_frames.log",
    benchmark:
        "benchmarks/{scene}/scene_frames.tsv"
    group: "scan"
    priority: PRIORITY_CHAIN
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
        settings=settings(S.SceneColmap),
        code=code("scene_colmap.py"),
    log:
        "logs/{scene}/scene_colmap.log",
    benchmark:
        "benchmarks/{scene}/scene_colmap.tsv"
    # First of the scene's jobs: it heads the cameras' chain (registration, sync, refinement,
    # triangulation, fit). One thread, so that it starts at once beside the other jobs: with two it
    # waited for a free pair of cores, which the one-core TSDF branch kept from it for minutes.
    priority: PRIORITY_CHAIN
    threads: 1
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
        sheet=SHEET_INPUT,
    output:
        "results/{scene}/scene/mesh_raw.ply",
    params:
        settings=settings(S.SceneTsdf),
        indoor=sheet_indoor,
        code=code("scene_tsdf.py"),
    log:
        "logs/{scene}/scene_tsdf.log",
    benchmark:
        "benchmarks/{scene}/scene_tsdf.tsv"
    priority: PRIORITY_CHAIN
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
        settings=settings(S.SceneMesh),
        code=code("scene_mesh.py"),
    log:
        "logs/{scene}/scene_mesh.log",
    benchmark:
        "benchmarks/{scene}/scene_mesh.tsv"
    priority: PRIORITY_CHAIN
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
        settings=settings(S.SceneMarkers),
        code=code("scene_markers.py"),
    log:
        "logs/{scene}/scene_markers.log",
    benchmark:
        "benchmarks/{scene}/scene_markers.tsv"
    group: "scan"
    priority: PRIORITY_CHAIN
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
        truth=f"{TRUTH}/{{scene}}/scene_mesh.ply",
        sheet=SHEET_INPUT,
    output:
        "results/{scene}/scene/eval.json",
    params:
        settings=settings(S.SceneEval),
        indoor=sheet_indoor,
        code=code("scene_eval.py"),
    log:
        "logs/{scene}/scene_eval.log",
    benchmark:
        "benchmarks/{scene}/scene_eval.tsv"
    priority: PRIORITY_COLLIDERS
    # One: two are hardly faster, and a two-thread job waits for both cores to be free.
    threads: 1
    resources:
        mem_mb=scaled(2000),
        runtime=scaled(15),
    conda:
        "../envs/scene.yaml"
    container:
        CONTAINER.format("scene")
    script:
        "../scripts/scene_eval.py"
