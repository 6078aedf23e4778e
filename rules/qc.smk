# Quality control per sequence, the overlay video, and the dataset's statistics, for `snakemake --report`.

report: "../report/workflow.rst"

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
        settings=settings(S.Qc),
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
        sheet=SHEET_INPUT,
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
        settings=settings(S.OverlayVideo),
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
