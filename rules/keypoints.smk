# Per view: the 2D keypoint detector on every frame the phone recorded.


rule keypoints_2d:
    """One person per view, COCO-WholeBody's body and feet with confidences, and a person box per raw frame."""
    input:
        unpack(keypoints_inputs),
    output:
        "results/{scene}/{sequence}/{view}/keypoints.npz",
    params:
        settings=settings(S.KeypointDetector),
        phone_folder=lambda w: phone_folder(w.scene, w.sequence, w.view),  # where imported keypoints lie
        code=code("keypoints_2d.py"),
    log:
        "logs/{scene}/{sequence}/{view}/keypoints_2d.log",
    benchmark:
        "benchmarks/{scene}/{sequence}/{view}/keypoints_2d.tsv"
    group: "views"
    priority: PRIORITY_CHAIN
    threads: 1
    resources:
        mem_mb=scaled(3000),
        runtime=scaled(20),
    conda:
        "../envs/human.yaml"
    container:
        CONTAINER.format("human")
    script:
        "../scripts/keypoints_2d.py"
