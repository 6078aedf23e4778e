# The built-in demo capture, generated when demo.enabled is true. A checkpoint: the rules that look
# into the data (which frames and recordings there are) or read the sheet's cells wait for it.
if WORKFLOW.demo:
    # What the demo writes per phone: the canonical layout, or a SpectacularAI recording.
    PHONE_FILES = {"canonical": ("intrinsics.json", "trajectory.json"), "spectacular": (LOG, CALIBRATION, "data.mp4")}

    checkpoint demo_capture:
        """Render the demo rooms' scans and their two-phone sequences; write the sheet and the ground truth."""
        output:
            manifest=DEMO_MANIFEST,  # first: the checkpoint's target, which the readers of the sheet and the data wait for
            sequences=WORKFLOW.sequences,
            scans=[f"{DATA}/{scene}/scene/cameras.json" for scene in SCENES],
            views=[f"{DATA}/{scene}/{sequence}/{view}/{name}" for scene, sequence in SEQUENCES for view in VIEWS
                   for name in PHONE_FILES[DEMO.phone_format]],
            truth_scenes=[f"{TRUTH}/{scene}/{name}" for scene in SCENES for name in ("scene_mesh.ply", "markers.tsv")],
            truth_sequences=[f"{TRUTH}/{scene}/{sequence}/{name}" for scene, sequence in SEQUENCES
                             for name in ("body.npz", "sync.json", "cameras_v1.npz", "cameras_v2.npz")],
        params:
            settings=settings(S.DemoCapture),
            data_root=lambda wildcards, output: str(Path(output.scans[0]).parents[2]),
            truth_root=lambda wildcards, output: str(Path(output.truth_scenes[0]).parents[1]),
            code=code("demo_capture.py"),
        log:
            "logs/demo_capture.log",
        benchmark:
            "benchmarks/demo_capture.tsv"
        threads: 2  # render processes side by side, forked once the room is built
        resources:
            mem_mb=scaled(3000),
            runtime=scaled(10 + 15 * len(SEQUENCES)),
        conda:
            "../envs/demo.yaml"
        container:
            CONTAINER.format("demo")
        script:
            "../scripts/demo_capture.py"
