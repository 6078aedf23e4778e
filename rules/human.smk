# Per sequence: 2D keypoints per view, cameras into the scene, triangulation, the SMPL fit, evaluation.


rule keypoints_2d:
    """One person per view, COCO-WholeBody's body and feet with confidences, and a person box per raw frame."""
    input:
        unpack(keypoints_inputs),
    output:
        "results/{scene}/{sequence}/{view}/keypoints.npz",
    params:
        backend=config["keypoints"]["backend"],
        simulated=config["keypoints"]["simulated"],
        import_layout=config["keypoints"]["import_layout"],
        import_person=config["keypoints"]["import_person"],
        phone_folder=lambda w: phone_folder(w.scene, w.sequence, w.view),  # where imported keypoints lie
        body_model=config["body_model"]["path"],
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


rule register_views:
    """Register frames sampled over the whole recording into the scene's sparse model; fit and drift-correct
    the phone trajectory (a camera per raw frame: no sync needed)."""
    input:
        model="results/{scene}/scene/sparse",
        database="results/{scene}/scene/database.db",
        frames="results/{scene}/{sequence}/{view}/frames",
        view="results/{scene}/{sequence}/{view}/view.json",
        trajectory="results/{scene}/{sequence}/{view}/trajectory.npz",
        keypoints="results/{scene}/{sequence}/{view}/keypoints.npz",
    output:
        fit="results/{scene}/{sequence}/{view}/registration.npz",
        report="results/{scene}/{sequence}/{view}/registration.json",
    params:
        samples=config["register"]["samples"],
        max_features=config["register"]["max_features"],
        first_octave=config["register"]["first_octave"],
        ratio=config["register"]["ratio"],
        max_error_px=config["register"]["max_error_px"],
        min_inliers=config["register"]["min_inliers"],
        min_registered_ratio=config["register"]["min_registered_ratio"],
        ransac_threshold_m=config["register"]["ransac_threshold_m"],
        with_scale=config["register"]["with_scale"],
        drift_knot_spacing_s=config["register"]["drift_knot_spacing_s"],
        drift_smoothness=config["register"]["drift_smoothness"],
        outlier_m=config["register"]["outlier_m"],
        outlier_deg=config["register"]["outlier_deg"],
        code=code("register_views.py"),
    log:
        "logs/{scene}/{sequence}/{view}/register_views.log",
    benchmark:
        "benchmarks/{scene}/{sequence}/{view}/register_views.tsv"
    priority: PRIORITY_CHAIN
    threads: 1  # SIFT and matching run frame by frame on one core: the two views register side by side
    resources:
        mem_mb=scaled(1500),
        runtime=scaled(30),
    conda:
        "../envs/scene.yaml"
    container:
        CONTAINER.format("scene")
    script:
        "../scripts/register_views.py"


rule refine_cameras:
    """Both phones' trajectories refined together: scene-point reprojection and two-view human consistency."""
    input:
        fits=expand("results/{{scene}}/{{sequence}}/{view}/registration.npz", view=VIEWS),
        keypoints=expand("results/{{scene}}/{{sequence}}/{view}/keypoints.npz", view=VIEWS),
        views=expand("results/{{scene}}/{{sequence}}/{view}/view.json", view=VIEWS),
        sync="results/{scene}/{sequence}/sync.json",
    output:
        cameras=expand("results/{{scene}}/{{sequence}}/{view}/cameras.npz", view=VIEWS),
        report="results/{scene}/{sequence}/cameras.json",
    params:
        smoothness=config["register"]["drift_smoothness"],
        human_weight=config["register"]["human_weight"],
        min_conf=config["triangulate"]["min_conf"],
        code=code("refine_cameras.py"),
    log:
        "logs/{scene}/{sequence}/refine_cameras.log",
    benchmark:
        "benchmarks/{scene}/{sequence}/refine_cameras.tsv"
    group: "cameras"
    priority: PRIORITY_CHAIN
    threads: 1
    resources:
        mem_mb=scaled(2500),
        runtime=scaled(30),
    conda:
        "../envs/scene.yaml"
    container:
        CONTAINER.format("scene")
    script:
        "../scripts/refine_cameras.py"


rule triangulate:
    """Swap repair, confidence-weighted DLT, robust refinement over the sequence (reprojection, bones, time)."""
    input:
        keypoints=expand("results/{{scene}}/{{sequence}}/{view}/keypoints.npz", view=VIEWS),
        cameras=expand("results/{{scene}}/{{sequence}}/{view}/cameras.npz", view=VIEWS),
        sync="results/{scene}/{sequence}/sync.json",
    output:
        "results/{scene}/{sequence}/keypoints3d.npz",
    params:
        # Settings of capture4d.human.triangulate (min_conf is QC's and refine_cameras')
        floor_conf=config["triangulate"]["floor_conf"],
        gate_px=config["triangulate"]["gate_px"],
        sigma_px=config["triangulate"]["sigma_px"],
        robust_px=config["triangulate"]["robust_px"],
        bone_sigma_m=config["triangulate"]["bone_sigma_m"],
        accel_sigma_mps2=config["triangulate"]["accel_sigma_mps2"],
        start_sigma_m=config["triangulate"]["start_sigma_m"],
        max_gap_s=config["triangulate"]["max_gap_s"],
        iterations=config["triangulate"]["iterations"],
        tolerance=config["triangulate"]["tolerance"],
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
        device=config["fit"]["device"],
        dtype=config["fit"]["dtype"],
        iterations_stage_a=config["fit"]["iterations_stage_a"],
        iterations_stage_b=config["fit"]["iterations_stage_b"],
        tolerance=config["fit"]["tolerance"],
        gmm_prior=config["fit"]["gmm_prior"],
        stance=config["fit"]["stance"],
        weights=config["fit"]["weights"],
        body_model=config["body_model"]["path"],
        code=code("fit_body.py"),
    log:
        "logs/{scene}/{sequence}/fit_body.log",
    benchmark:
        "benchmarks/{scene}/{sequence}/fit_body.tsv"
    priority: PRIORITY_CHAIN
    # One: the LM fit's banded solve is serial, and on the demo 2 threads were no faster (23.7 vs
    # 23.4 s wall); on one core it starts beside the colliders' long job instead of waiting for it.
    threads: 1
    resources:
        mem_mb=scaled(1500, 6),
        runtime=scaled(10, 0.1),
        gpu=1 if config["fit"]["device"] == "cuda" else 0,  # sbatch --gpus=1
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
    output:
        body="results/{scene}/{sequence}/body_aligned.npz",
        cameras=expand("results/{{scene}}/{{sequence}}/{view}/cameras_aligned.npz", view=VIEWS),
        report="results/{scene}/{sequence}/contact.json",
    params:
        contacts=sheet_cells("contacts"),
        sheet=config["sequences"],  # named in messages
        method=config["contact"]["method"],
        gate_m=config["contact"]["gate_m"],
        tolerance_m=config["contact"]["tolerance_m"],
        scan_gate_px=config["contact"]["scan_gate_px"],
        use_proposed=config["contact"]["use_proposed"],
        propose=config["contact"]["propose"],
        body_model=config["body_model"]["path"],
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
