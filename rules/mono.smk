# The paper's monocular baseline (supplementary section 2) on one view of a sequence: per-chunk
# cameras and depth maps, a body per frame, chained and scaled to metres (eq. 3-6), registered
# into the scan's world, evaluated side by side with the two-view result. Off unless mono.enabled.


rule mono_scene:
    """Per chunk of the view's frames: cameras and depth maps in the chunk's own scale (pycolmap, or imported)."""
    input:
        unpack(mono_scene_inputs),
    output:
        directory("results/{scene}/{sequence}/mono/{view}/chunks"),
    params:
        settings=settings(S.MonoScene),
        code=code("mono_scene.py"),
    log:
        "logs/{scene}/{sequence}/mono/{view}/mono_scene.log",
    benchmark:
        "benchmarks/{scene}/{sequence}/mono/{view}/mono_scene.tsv"
    threads: 2
    resources:
        mem_mb=scaled(2000),
        runtime=scaled(30),
    conda:
        "../envs/scene.yaml"
    container:
        CONTAINER.format("scene")
    script:
        "../scripts/mono_scene.py"


rule mono_human:
    """SMPL per frame in the view's camera with eq. 5's weak-perspective camera (single-view fit, or imported)."""
    input:
        unpack(mono_human_inputs),
    output:
        "results/{scene}/{sequence}/mono/{view}/human.npz",
    params:
        settings=settings(S.MonoHuman),
        code=code("mono_human.py"),
    log:
        "logs/{scene}/{sequence}/mono/{view}/mono_human.log",
    benchmark:
        "benchmarks/{scene}/{sequence}/mono/{view}/mono_human.tsv"
    threads: 2
    resources:
        mem_mb=scaled(1500, 2),
        runtime=scaled(10, 0.05),
    conda:
        "../envs/human.yaml"
    container:
        CONTAINER.format("human")
    script:
        "../scripts/mono_human.py"


rule mono_align:
    """Chunks chained (eq. 3-4), metric scale (eq. 6), body and cameras into the scan's world."""
    input:
        chunks="results/{scene}/{sequence}/mono/{view}/chunks",
        human="results/{scene}/{sequence}/mono/{view}/human.npz",
        registration="results/{scene}/{sequence}/{view}/registration.npz",
        view="results/{scene}/{sequence}/{view}/view.json",
        sync="results/{scene}/{sequence}/sync.json",
    output:
        body="results/{scene}/{sequence}/mono/{view}/body.npz",
        cameras="results/{scene}/{sequence}/mono/{view}/cameras.npz",
        report="results/{scene}/{sequence}/mono/{view}/mono.json",
    params:
        settings=settings(S.MonoAlign),
        code=code("mono_align.py"),
    log:
        "logs/{scene}/{sequence}/mono/{view}/mono_align.log",
    benchmark:
        "benchmarks/{scene}/{sequence}/mono/{view}/mono_align.tsv"
    threads: 1
    resources:
        mem_mb=scaled(2000, 4),
        runtime=scaled(10, 0.02),
    conda:
        "../envs/human.yaml"
    container:
        CONTAINER.format("human")
    script:
        "../scripts/mono_align.py"


rule mono_evaluate:
    """The monocular body and cameras against ground truth, beside the two-view result of the same view."""
    input:
        body="results/{scene}/{sequence}/mono/{view}/body.npz",
        cameras="results/{scene}/{sequence}/mono/{view}/cameras.npz",
        view="results/{scene}/{sequence}/{view}/view.json",
        sync="results/{scene}/{sequence}/sync.json",
        truth_body=f"{TRUTH}/{{scene}}/{{sequence}}/body.npz",
        truth_cameras=f"{TRUTH}/{{scene}}/{{sequence}}/cameras_{{view}}.npz",
        two_view_body="results/{scene}/{sequence}/body_aligned.npz",
        two_view_cameras="results/{scene}/{sequence}/{view}/cameras_aligned.npz",
    output:
        "results/{scene}/{sequence}/mono/{view}/eval.json",
    params:
        code=code("mono_evaluate.py"),
    log:
        "logs/{scene}/{sequence}/mono/{view}/mono_evaluate.log",
    benchmark:
        "benchmarks/{scene}/{sequence}/mono/{view}/mono_evaluate.tsv"
    threads: 1
    resources:
        mem_mb=scaled(1000, 1),
        runtime=scaled(5, 0.01),
    conda:
        "../envs/human.yaml"
    container:
        CONTAINER.format("human")
    script:
        "../scripts/mono_evaluate.py"


rule mono_all:
    """Target: the monocular baseline of every sequence (snakemake mono_all, with or without mono.enabled;
    the default target builds it through eval.json when mono.enabled and ground truth exists)."""
    input:
        mono_targets(),
