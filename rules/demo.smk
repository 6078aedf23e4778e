# The built-in demo capture, generated when config demo.enabled is true.
if DEMO["enabled"]:
    # What the demo writes per phone: the canonical layout, or a SpectacularAI recording.
    PHONE_FILES = {"canonical": ("intrinsics.json", "trajectory.json"), "spectacular": (LOG, CALIBRATION, "data.mp4")}

    rule demo_capture:
        """Render the demo room's scan and a two-phone sequence; write sheets and ground truth."""
        output:
            sequences=config["sequences"],
            scan=f"{DATA}/{DEMO['scene']}/scene/cameras.json",
            views=expand(
                f"{DATA}/{DEMO['scene']}/{DEMO['sequence']}/{{view}}/{{name}}",
                view=VIEWS,
                name=PHONE_FILES[DEMO["phone_format"]],
            ),
            truth_mesh=f"{TRUTH}/{DEMO['scene']}/scene_mesh.ply",
            truth_markers=f"{TRUTH}/{DEMO['scene']}/markers.tsv",
            truth_sequence=expand(
                f"{TRUTH}/{DEMO['scene']}/{DEMO['sequence']}/{{name}}",
                name=("body.npz", "sync.json", "cameras_v1.npz", "cameras_v2.npz"),
            ),
        params:
            data_root=lambda wildcards, output: str(Path(output.scan).parents[2]),
            truth_root=lambda wildcards, output: str(Path(output.truth_mesh).parents[1]),
            settings=DEMO,
        log:
            "logs/demo_capture.log",
        benchmark:
            "benchmarks/demo_capture.tsv"
        threads: 1
        resources:
            mem_mb=4000,
            runtime=30,
        conda:
            "../envs/demo.yaml"
        container:
            CONTAINER.format("demo")
        script:
            "../scripts/demo_capture.py"
