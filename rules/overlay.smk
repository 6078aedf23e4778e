# Overlay videos: the fitted body drawn into both views.


rule overlay_video:
    """Both views side by side with the aligned body mesh, its skeleton and the 2D keypoints drawn in."""
    input:
        body="results/{scene}/{sequence}/body_aligned.npz",
        cameras=expand("results/{{scene}}/{{sequence}}/{view}/cameras_aligned.npz", view=VIEWS),
        keypoints=expand("results/{{scene}}/{{sequence}}/{view}/keypoints.npz", view=VIEWS),
        frames=expand("results/{{scene}}/{{sequence}}/{view}/frames", view=VIEWS),
        sync="results/{scene}/{sequence}/sync.json",
    output:
        report("results/{scene}/{sequence}/qc/overlay.mp4", caption="../report/overlay.rst",
               category="Sequence {scene}/{sequence}", subcategory="Overlay"),
    params:
        max_height=config["overlay"]["max_height"],
        step=config["overlay"]["step"],
        mesh_alpha=config["overlay"]["mesh_alpha"],
        crf=config["overlay"]["crf"],
        preset=config["overlay"]["preset"],
        body_model=config["body_model"]["path"],
        code=code("overlay_video.py"),
    log:
        "logs/{scene}/{sequence}/overlay_video.log",
    benchmark:
        "benchmarks/{scene}/{sequence}/overlay_video.tsv"
    group: "finish"
    priority: PRIORITY_CHAIN
    threads: 1
    resources:
        mem_mb=scaled(1500, 1),
        runtime=scaled(5, 0.03),
    conda:
        "../envs/human.yaml"
    container:
        CONTAINER.format("human")
    script:
        "../scripts/overlay_video.py"


OVERLAY_TARGETS = [f"results/{scene}/{sequence}/qc/overlay.mp4" for scene, sequence in SEQUENCES]
