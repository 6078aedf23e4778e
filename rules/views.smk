# Per sequence and phone: frames upright, the phone's trajectory per frame; then both views synchronised.


rule view_frames:
    """Frames from the phone's images/ or video, turned upright and scaled; intrinsics of the stored image."""
    input:
        intrinsics=view_input("intrinsics.json"),
    output:
        frames=directory("results/{scene}/{sequence}/{view}/frames"),
        view="results/{scene}/{sequence}/{view}/view.json",
    params:
        **config["views"],
    log:
        "logs/{scene}/{sequence}/{view}/view_frames.log",
    benchmark:
        "benchmarks/{scene}/{sequence}/{view}/view_frames.tsv"
    group: "views"
    threads: 1
    resources:
        mem_mb=scaled(1000),
        runtime=scaled(10),
    conda:
        "../envs/scene.yaml"
    container:
        CONTAINER.format("scene")
    script:
        "../scripts/view_frames.py"


rule view_trajectory:
    """The phone's own SLAM trajectory, one upright-camera pose per frame, gaps filled and reported."""
    input:
        trajectory=view_input("trajectory.json"),
        view="results/{scene}/{sequence}/{view}/view.json",
    output:
        poses="results/{scene}/{sequence}/{view}/trajectory.npz",
        report="results/{scene}/{sequence}/{view}/trajectory.json",
    log:
        "logs/{scene}/{sequence}/{view}/view_trajectory.log",
    benchmark:
        "benchmarks/{scene}/{sequence}/{view}/view_trajectory.tsv"
    group: "views"
    threads: 1
    resources:
        mem_mb=scaled(500),
        runtime=scaled(5),
    conda:
        "../envs/scene.yaml"
    container:
        CONTAINER.format("scene")
    script:
        "../scripts/view_trajectory.py"


rule sync_views:
    """Cut both views to their common interval from the sheet's v1_start/v2_start; propose both from the cue."""
    input:
        frames=expand("results/{{scene}}/{{sequence}}/{view}/frames", view=VIEWS),
        views=expand("results/{{scene}}/{{sequence}}/{view}/view.json", view=VIEWS),
        sheet=config["sequences"],
    output:
        sync="results/{scene}/{sequence}/sync.json",
        plot="results/{scene}/{sequence}/sync.png",
    params:
        **config["sync"],
    log:
        "logs/{scene}/{sequence}/sync_views.log",
    benchmark:
        "benchmarks/{scene}/{sequence}/sync_views.tsv"
    group: "views"
    threads: 1
    resources:
        mem_mb=scaled(1000),
        runtime=scaled(10),
    conda:
        "../envs/scene.yaml"
    container:
        CONTAINER.format("scene")
    script:
        "../scripts/sync_views.py"
