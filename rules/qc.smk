# Quality control per sequence and statistics of the dataset, for `snakemake --report`.

report: "../report/workflow.rst"

QC_THRESHOLDS = {
    "min_registered_ratio": config["register"]["min_registered_ratio"],  # per view, registered / sampled frames
    "max_registration_px": 2.0,  # median reprojection of scene points over the whole trajectory
    "min_keypoint_conf": config["triangulate"]["min_conf"],  # 2D keypoints counted in reprojection errors
    "max_reprojection_px": 8.0,  # median reprojection of the fitted body's joints per view
    "max_foot_sliding_mm": 5.0,  # mean per-frame displacement of foot points in contact
    "max_sync_disagreement_frames": config["sync"]["max_disagreement_frames"],  # sheet start vs proposal
    "max_contact_residual_m": config["contact"]["gate_m"],  # feet to markers, of the result kept
}

# The figures of a sequence, each in the report under the sequence's category.
QC_FIGURES = {
    name: report(f"results/{{scene}}/{{sequence}}/qc/{name}.png", caption=f"../report/qc_{name}.rst",
                 category="Sequence {scene}/{sequence}", subcategory=subcategory)
    for name, subcategory in (("registration", "Cameras"), ("sync", "Cameras"), ("keypoints", "Human"),
                              ("fit_losses", "Human"), ("feet", "Human"), ("top_view", "Scene"))
}


rule qc:
    """Figures and pass/warn checks of one sequence: cameras, keypoints, fit, feet, paths, sync; an overview page."""
    input:
        unpack(lambda w: {"evaluation": f"results/{w.scene}/{w.sequence}/eval.json"} if has_truth(w.scene) else {}),
        registrations=expand("results/{{scene}}/{{sequence}}/{view}/registration.json", view=VIEWS),
        cameras=expand("results/{{scene}}/{{sequence}}/{view}/cameras.npz", view=VIEWS),
        aligned_cameras=expand("results/{{scene}}/{{sequence}}/{view}/cameras_aligned.npz", view=VIEWS),
        keypoints3d="results/{scene}/{sequence}/keypoints3d.npz",
        body="results/{scene}/{sequence}/body_aligned.npz",
        fit="results/{scene}/{sequence}/fit.json",
        sync="results/{scene}/{sequence}/sync.json",
        sync_plot="results/{scene}/{sequence}/sync.png",
        contact="results/{scene}/{sequence}/contact.json",
        replay="results/{scene}/{sequence}/sim/replay.json",
        heightmap="results/{scene}/scene/heightmap.npz",
    output:
        qc="results/{scene}/{sequence}/qc/qc.json",
        **QC_FIGURES,
        overview=report("results/{scene}/{sequence}/qc/overview.html", caption="../report/qc_overview.rst",
                        category="Sequence {scene}/{sequence}", subcategory="Overview"),
    params:
        thresholds=QC_THRESHOLDS,
        stance=config["fit"]["stance"],
        code=code("qc.py"),
    log:
        "logs/{scene}/{sequence}/qc.log",
    benchmark:
        "benchmarks/{scene}/{sequence}/qc.tsv"
    group: "finish"
    threads: 1
    resources:
        mem_mb=scaled(1500, 1),
        runtime=scaled(5, 0.01),
    conda:
        "../envs/human.yaml"
    container:
        CONTAINER.format("human")
    script:
        "../scripts/qc.py"


rule dataset_stats:
    """Figure 3's histograms over the sequences that finished, their statistics, and a table with the
    failed ones (the sheet's, and those whose inputs are missing or whose last run failed, with the reason)."""
    input:
        qc=lambda w: [f"results/{scene}/{sequence}/qc/qc.json" for scene, sequence in finished()],
        heightmaps=lambda w: [f"results/{scene}/scene/heightmap.npz" for scene in sorted({s for s, _ in finished()})],
    output:
        stats="results/dataset/stats.json",
        figure3=report("results/dataset/figure3.png", caption="../report/dataset_figure3.rst", category="Dataset"),
        table="results/dataset/sequences.tsv",
        table_html=report("results/dataset/sequences.html", caption="../report/dataset_sequences.rst",
                          category="Dataset"),
    params:
        sequences=lambda w: finished(),
        scenes=lambda w: sorted({scene for scene, _ in finished()}),
        failed=lambda w: [(scene, sequence, "; ".join(failures(scene, sequence)))
                          for scene, sequence in SEQUENCES if failures(scene, sequence)],
        failed_in_sheet=sheet_failed,
        code=code("dataset_stats.py"),
    log:
        "logs/dataset_stats.log",
    benchmark:
        "benchmarks/dataset_stats.tsv"
    threads: 1
    resources:
        mem_mb=scaled(1000),
        runtime=scaled(5),
    conda:
        "../envs/human.yaml"
    container:
        CONTAINER.format("human")
    script:
        "../scripts/dataset_stats.py"


QC_TARGETS = [f"results/{scene}/{sequence}/qc/{name}" for scene, sequence in SEQUENCES
              for name in ("qc.json", "overview.html")]
QC_TARGETS += ["results/dataset/stats.json", "results/dataset/figure3.png", "results/dataset/sequences.tsv",
               "results/dataset/sequences.html"]
