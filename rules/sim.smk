# Simulator export: scene colliders once per scene; humanoid, motion clips, skill plan and a
# MuJoCo replay check once per sequence.


rule export_scene:
    """The scene for simulators: OBJ + URDF (IsaacGym), convex colliders in an MJCF (MuJoCo), height map."""
    input:
        mesh="results/{scene}/scene/mesh.ply",
        heightmap="results/{scene}/scene/heightmap.npz",
    output:
        obj="results/{scene}/sim/scene.obj",
        urdf="results/{scene}/sim/scene.urdf",
        mjcf="results/{scene}/sim/scene.xml",
        heightmap="results/{scene}/sim/heightmap.npz",
        report="results/{scene}/sim/colliders.json",
    params:
        settings=settings(S.ExportScene),
        code=code("export_scene.py"),
    log:
        "logs/{scene}/export_scene.log",
    benchmark:
        "benchmarks/{scene}/export_scene.tsv"
    priority: PRIORITY_COLLIDERS
    threads: 1
    resources:
        mem_mb=scaled(2000),
        runtime=scaled(60),
    conda:
        "../envs/sim.yaml"
    container:
        CONTAINER.format("sim")
    script:
        "../scripts/export_scene.py"


rule export_sim:
    """The sequence for simulators: humanoid MJCF, AMASS / PHC / qpos clips, the skill plan."""
    input:
        body="results/{scene}/{sequence}/body_aligned.npz",
        sync="results/{scene}/{sequence}/sync.json",
        heightmap="results/{scene}/scene/heightmap.npz",
        sheet=SHEET_INPUT,
    output:
        humanoid="results/{scene}/{sequence}/sim/humanoid.xml",
        qpos="results/{scene}/{sequence}/sim/qpos.npz",
        amass="results/{scene}/{sequence}/sim/motion_amass.npz",
        phc="results/{scene}/{sequence}/sim/motion_phc.pkl",
        plan="results/{scene}/{sequence}/sim/plan.json",
    params:
        settings=settings(S.ExportSim),
        skills=sheet_cells("skills"),
        sheet=lambda w: WORKFLOW.sequences,  # named in messages
        code=code("export_sim.py"),
    log:
        "logs/{scene}/{sequence}/export_sim.log",
    benchmark:
        "benchmarks/{scene}/{sequence}/export_sim.tsv"
    group: "finish"
    threads: 1
    resources:
        mem_mb=scaled(1500, 1),
        runtime=scaled(5, 0.01),
    conda:
        "../envs/sim.yaml"
    container:
        CONTAINER.format("sim")
    script:
        "../scripts/export_sim.py"


rule replay_sim:
    """MuJoCo replay of the clip in its scene: tracking and skill rewards, penetration, foot contact."""
    input:
        humanoid="results/{scene}/{sequence}/sim/humanoid.xml",
        qpos="results/{scene}/{sequence}/sim/qpos.npz",
        plan="results/{scene}/{sequence}/sim/plan.json",
        scene="results/{scene}/sim/scene.xml",
        heightmap="results/{scene}/sim/heightmap.npz",
    output:
        report="results/{scene}/{sequence}/sim/replay.json",
        frames="results/{scene}/{sequence}/sim/replay.npz",
    params:
        settings=settings(S.ReplaySim),
        code=code("replay_sim.py"),
    log:
        "logs/{scene}/{sequence}/replay_sim.log",
    benchmark:
        "benchmarks/{scene}/{sequence}/replay_sim.tsv"
    group: "finish"
    threads: 1
    resources:
        mem_mb=scaled(2000),
        runtime=scaled(10),
    conda:
        "../envs/sim.yaml"
    container:
        CONTAINER.format("sim")
    script:
        "../scripts/replay_sim.py"
