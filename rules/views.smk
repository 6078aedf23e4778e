# Per sequence and phone: the recording checked, frames upright, the phone's trajectory per frame,
# each phone registered into the scene; then both views synchronised (from the cue in the frames
# and from the registered views' keypoints) and both phones' cameras refined together.


rule check_recording:
    """Both phones' recordings are there and readable (intrinsics, trajectory, frames), checked in a
    rule of its own so that a sequence with a missing or bad file fails alone under --keep-going."""
    input:
        unpack(lambda w: {f"{view}_{role}": path for view in VIEWS
                          for role, path in recording_files(w.scene, w.sequence, view).items()}),
        sheet=SHEET_INPUT,
    output:
        "results/{scene}/{sequence}/recording.json",
    params:
        folders=lambda w: {view: view_folder(w.scene, w.sequence, view) for view in VIEWS},
        code=code("check_recording.py"),
    log:
        "logs/{scene}/{sequence}/check_recording.log",
    benchmark:
        "benchmarks/{scene}/{sequence}/check_recording.tsv"
    priority: PRIORITY_CHAIN
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    conda:
        "../envs/scene.yaml"
    container:
        CONTAINER.format("scene")
    script:
        "../scripts/check_recording.py"


rule view_ingest:
    """A SpectacularAI recording through the SDK's VIO: the view's canonical intrinsics, trajectory and video."""
    input:
        unpack(recording_inputs),
    output:
        intrinsics="results/{scene}/{sequence}/{view}/recording/intrinsics.json",
        trajectory="results/{scene}/{sequence}/{view}/recording/trajectory.json",
        video="results/{scene}/{sequence}/{view}/recording/video.mp4",  # a link to the recording's video
        report="results/{scene}/{sequence}/{view}/ingest.json",
    params:
        settings=settings(S.ViewIngest),
        code=code("view_ingest.py"),
    log:
        "logs/{scene}/{sequence}/{view}/view_ingest.log",
    benchmark:
        "benchmarks/{scene}/{sequence}/{view}/view_ingest.tsv"
    priority: PRIORITY_CHAIN
    threads: 1
    resources:
        mem_mb=2000,
        runtime=30,
    conda:
        "../envs/spectacularai.yaml"
    container:
        CONTAINER.format("spectacularai")
    script:
        "../scripts/view_ingest.py"


rule view_frames:
    """Frames from the phone's images/ or video by frame number, each decoded and checked, turned upright and
    scaled, short gaps filled (listed in view.json); intrinsics of the stored image."""
    input:
        unpack(view_inputs("intrinsics", "frames")),
        checked="results/{scene}/{sequence}/recording.json",
        sheet=SHEET_INPUT,
    output:
        frames=directory("results/{scene}/{sequence}/{view}/frames"),
        view="results/{scene}/{sequence}/{view}/view.json",
    params:
        settings=settings(S.ViewFrames),
        folder=lambda w: view_folder(w.scene, w.sequence, w.view),
        code=code("view_frames.py"),
    log:
        "logs/{scene}/{sequence}/{view}/view_frames.log",
    benchmark:
        "benchmarks/{scene}/{sequence}/{view}/view_frames.tsv"
    group: "views"
    priority: PRIORITY_CHAIN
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
        unpack(view_inputs("trajectory")),
        checked="results/{scene}/{sequence}/recording.json",
        view="results/{scene}/{sequence}/{view}/view.json",
    output:
        poses="results/{scene}/{sequence}/{view}/trajectory.npz",
        report="results/{scene}/{sequence}/{view}/trajectory.json",
    params:
        settings=settings(S.ViewTrajectory),
        code=code("view_trajectory.py"),
    log:
        "logs/{scene}/{sequence}/{view}/view_trajectory.log",
    benchmark:
        "benchmarks/{scene}/{sequence}/{view}/view_trajectory.tsv"
    group: "views"
    priority: PRIORITY_CHAIN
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
    """Cut both views to their common interval from the sheet's v1_start/v2_start; propose both from the
    cue's vanishing and the offset at which the registered views' keypoints agree best."""
    input:
        frames=expand("results/{{scene}}/{{sequence}}/{view}/frames", view=VIEWS),
        views=expand("results/{{scene}}/{{sequence}}/{view}/view.json", view=VIEWS),
        keypoints=expand("results/{{scene}}/{{sequence}}/{view}/keypoints.npz", view=VIEWS),
        registrations=expand("results/{{scene}}/{{sequence}}/{view}/registration.npz", view=VIEWS),
        sheet=SHEET_INPUT,
    output:
        sync="results/{scene}/{sequence}/sync.json",
        plot="results/{scene}/{sequence}/sync.png",
    params:
        settings=settings(S.SyncViews),
        starts=sheet_cells("v1_start", "v2_start"),
        sheet=lambda w: WORKFLOW.sequences,  # named in messages
        code=code("sync_views.py"),
    log:
        "logs/{scene}/{sequence}/sync_views.log",
        # A log, so that it outlives a failed job: the evidence a row without indices is annotated from.
        evidence="logs/{scene}/{sequence}/sync_evidence.png",
    benchmark:
        "benchmarks/{scene}/{sequence}/sync_views.tsv"
    group: "cameras"  # after both views' registrations (it reads their cameras), before the refinement
    priority: PRIORITY_CHAIN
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
        settings=settings(S.RegisterViews),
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
        settings=settings(S.RefineCameras),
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
