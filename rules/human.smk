# Per sequence: triangulation, the SMPL fit, the contact alignment, the evaluation against ground truth.


rule triangulate:
    """Swap repair, confidence-weighted DLT, robust refinement over the sequence (reprojection, bones, time)."""
    input:
        keypoints=expand("results/{{scene}}/{{sequence}}/{view}/keypoints.npz", view=VIEWS),
        cameras=expand("results/{{scene}}/{{sequence}}/{view}/cameras.npz", view=VIEWS),
        sync="results/{scene}/{sequence}/sync.json",
    output:
        "results/{scene}/{sequence}/keypoints3d.npz",
    params:
        settings=settings(S.Triangulate),
        code=code("triangulate.py"),
    log:
        "logs/{scene}/{sequence}/triangulate.log",
    benchmark:
        "benchmarks/{scene}/{sequence}/triangulate.tsv"
    group: "cameras"
    priority: PRIORITY_CHAIN
    threads: 1
    resources:
        mem_mb=scaled(2500),
        runtime=scaled(20),
    conda:
        "../envs/human.yaml"
    container:
        CONTAINER.format("human")
    script:
        "../scripts/triangulate.py"


rule fit_body:
    """The staged SMPL fit over the whole sequence, with scene terms from the height map."""
    input:
        keypoints3d="results/{scene}/{sequence}/keypoints3d.npz",
        cameras=expand("results/{{scene}}/{{sequence}}/{view}/cameras.npz", view=VIEWS),
        heightmap="results/{scene}/scene/heightmap.npz",
        sync="results/{scene}/{sequence}/sync.json",
    output:
        body="results/{scene}/{sequence}/body.npz",
        report="results/{scene}/{sequence}/fit.json",  # the losses per stage, the final terms
    params:
        settings=settings(S.FitBody),
        code=code("fit_body.py"),
    log:
        "logs/{scene}/{sequence}/fit_body.log",
    benchmark:
        "benchmarks/{scene}/{sequence}/fit_body.tsv"
    priority: PRIORITY_CHAIN
    # One: the LM fit's banded solve is serial, and two threads are no faster; on one core it
    # starts beside the colliders' long job instead of waiting for it.
    threads: 1
    resources:
        mem_mb=scaled(1500, 6),
        runtime=scaled(10, 0.1),
        gpu=1 if FIT.device == "cuda" else 0,  # sbatch --gpus=1
    conda:
        "../envs/human.yaml"
    container:
        CONTAINER.format("human")
    script:
        "../scripts/fit_body.py"


rule align_contact:
    """The paper's contact alignment: yaw and translation moving body and cameras onto the markers."""
    input:
        unpack(marker_inputs),
        body="results/{scene}/{sequence}/body.npz",
        cameras=expand("results/{{scene}}/{{sequence}}/{view}/cameras.npz", view=VIEWS),
        registrations=expand("results/{{scene}}/{{sequence}}/{view}/registration.npz", view=VIEWS),
        sync="results/{scene}/{sequence}/sync.json",
        sheet=SHEET_INPUT,
    output:
        body="results/{scene}/{sequence}/body_aligned.npz",
        cameras=expand("results/{{scene}}/{{sequence}}/{view}/cameras_aligned.npz", view=VIEWS),
        report="results/{scene}/{sequence}/contact.json",
    params:
        settings=settings(S.AlignContact),
        contacts=sheet_cells("contacts"),
        sheet=lambda w: WORKFLOW.sequences,  # named in messages
        code=code("align_contact.py"),
    log:
        "logs/{scene}/{sequence}/align_contact.log",
    benchmark:
        "benchmarks/{scene}/{sequence}/align_contact.tsv"
    group: "finish"
    priority: PRIORITY_CHAIN
    threads: 1
    resources:
        mem_mb=scaled(1500, 2),
        runtime=scaled(5, 0.01),
    conda:
        "../envs/human.yaml"
    container:
        CONTAINER.format("human")
    script:
        "../scripts/align_contact.py"


rule evaluate:
    """The final cameras, keypoints and body against ground truth: the world-frame motion metrics, and the 2D detector's error."""
    input:
        unpack(monocular_evaluation),
        body="results/{scene}/{sequence}/body_aligned.npz",
        keypoints3d="results/{scene}/{sequence}/keypoints3d.npz",
        cameras=expand("results/{{scene}}/{{sequence}}/{view}/cameras_aligned.npz", view=VIEWS),
        views=expand("results/{{scene}}/{{sequence}}/{view}/view.json", view=VIEWS),
        keypoints=expand("results/{{scene}}/{{sequence}}/{view}/keypoints.npz", view=VIEWS),
        sync="results/{scene}/{sequence}/sync.json",
        truth_body=f"{TRUTH}/{{scene}}/{{sequence}}/body.npz",
        truth_cameras=expand(f"{TRUTH}/{{{{scene}}}}/{{{{sequence}}}}/cameras_{{view}}.npz", view=VIEWS),
        truth_sync=f"{TRUTH}/{{scene}}/{{sequence}}/sync.json",
    output:
        "results/{scene}/{sequence}/eval.json",
    params:
        code=code("evaluate.py"),
    log:
        "logs/{scene}/{sequence}/evaluate.log",
    benchmark:
        "benchmarks/{scene}/{sequence}/evaluate.tsv"
    group: "finish"
    priority: PRIORITY_CHAIN
    threads: 1
    resources:
        mem_mb=scaled(1000, 1),
        runtime=scaled(5, 0.01),
    conda:
        "../envs/human.yaml"
    container:
        CONTAINER.format("human")
    script:
        "../scripts/evaluate.py"
