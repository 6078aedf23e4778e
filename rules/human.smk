# Per sequence: 2D keypoints per view, cameras into the scene, triangulation, the SMPL fit, evaluation.


rule keypoints_2d:
    """One person per view, COCO-17 with confidences, and a person box per synchronised frame."""
    input:
        view="results/{scene}/{sequence}/{view}/view.json",
        sync="results/{scene}/{sequence}/sync.json",
        truth_body=f"{TRUTH}/{{scene}}/{{sequence}}/body.npz",
        truth_cameras=f"{TRUTH}/{{scene}}/{{sequence}}/cameras_{{view}}.npz",
        truth_scene=f"{TRUTH}/{{scene}}/scene_mesh.ply",
    output:
        "results/{scene}/{sequence}/{view}/keypoints.npz",
    params:
        backend=config["keypoints"]["backend"],
        simulated=config["keypoints"]["simulated"],
        body_model=config["body_model"]["path"],
    log:
        "logs/{scene}/{sequence}/{view}/keypoints_2d.log",
    benchmark:
        "benchmarks/{scene}/{sequence}/{view}/keypoints_2d.tsv"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=20,
    conda:
        "../envs/human.yaml"
    container:
        CONTAINER.format("human")
    script:
        "../scripts/keypoints_2d.py"


rule register_views:
    """Register sampled frames into the scene's sparse model; fit and drift-correct the phone trajectory."""
    input:
        model="results/{scene}/scene/sparse",
        database="results/{scene}/scene/database.db",
        frames="results/{scene}/{sequence}/{view}/frames",
        view="results/{scene}/{sequence}/{view}/view.json",
        trajectory="results/{scene}/{sequence}/{view}/trajectory.npz",
        keypoints="results/{scene}/{sequence}/{view}/keypoints.npz",
        sync="results/{scene}/{sequence}/sync.json",
    output:
        cameras="results/{scene}/{sequence}/{view}/cameras.npz",
        report="results/{scene}/{sequence}/{view}/registration.json",
    params:
        **config["register"],
    log:
        "logs/{scene}/{sequence}/{view}/register_views.log",
    benchmark:
        "benchmarks/{scene}/{sequence}/{view}/register_views.tsv"
    threads: 2
    resources:
        mem_mb=3000,
        runtime=30,
    conda:
        "../envs/scene.yaml"
    container:
        CONTAINER.format("scene")
    script:
        "../scripts/register_views.py"
