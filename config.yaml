# Default configuration: generate the built-in demo capture and run it end to end.
# Every key is required (schemas/config.schema.yaml); override any of them on the
# command line, a nested key as YAML under its top-level key, e.g.
# `snakemake --cores 2 --config 'scene={tsdf: {voxel_m: 0.02, sdf_trunc_m: 0.1}}'`, or pass
# your own file with --configfile.

data_root: data                 # inputs in the canonical layout: <data_root>/<scene>/scene, <data_root>/<scene>/<sequence>/v1, v2
sequences: data/sequences.tsv   # the sequence sheet (schemas/sequences.schema.yaml)
markers: data/markers.tsv       # optional surveyed contact markers per scene (schemas/markers.schema.yaml);
                                # they win over the markers detected in the scan
truth_root: groundtruth         # ground truth of synthetic captures: <truth_root>/<scene>/...; "" when there is none

demo:
  enabled: true                 # generate the demo capture into data_root (overwrites its sheets)
  scene: demo
  sequence: seq0
  seed: 0
  scan_frames: 48               # RGB-D keyframes of the scene scan
  duration_s: null              # cut the performance short (tests); null = the whole 15 s script
  phone_format: canonical       # canonical (images/, intrinsics.json, trajectory.json), or spectacular: each phone
                                # as a SpectacularAI recording (video, IMU, calibration) read by the SDK's VIO
  scenes: 1                     # a demo dataset: this many rooms (demo, demo1, ...; each a little larger) ...
  sequences: 1                  # ... with this many sequences each (seq0, seq1, ...: other motions, markers, performers)

body_model:
  path: standin                 # "standin" (built in) or your SMPL_NEUTRAL.pkl / .npz

scene:
  colmap:
    matcher: exhaustive         # exhaustive; covisible (only the pairs whose poses and depth see a common surface,
                                # README); or sequential for long scans
    sequential_overlap: 10
    min_overlap: 0.01           # covisible: a pair is matched when each sees this share of the other's depth
    max_features: 4096
    first_octave: 0             # SIFT's first octave: 0 finds features on the scan's images as they are, -1
                                # (COLMAP's default) on each doubled first. Demo: 0 gave 8466 points (19777),
                                # scene_colmap 24 CPU s (74), register_views half its CPU, cameras unchanged
    min_points_per_image: 20    # an image counts as registered when it observes this many points
  tsdf:
    voxel_m: 0.01               # release default; 0.02 for a fast run
    sdf_trunc_m: 0.1
    depth_trunc_indoor_m: 4.0
    depth_trunc_outdoor_m: 5.0
  mesh:
    min_component_m: 0.2        # drop connected pieces whose bounding-box diagonal is smaller
    target_faces: 200000
  heightmap:
    cell_m: 0.05
    max_above_floor_m: 2.0      # ignore surfaces higher than this above the floor (ceilings)
  eval:
    samples: 200000             # points sampled on each mesh for chamfer and F-score
  markers:                      # ArUco (DICT_4X4_50) contact markers found in the scan's images
    min_views: 3                # images that must see a marker
    max_error_px: 2.0           # drop an image whose corners reproject worse than this

views:
  scale: 1.0                    # upright frames are scaled by this (1.0 = as recorded)
  jpeg_quality: 92
  max_gap_frames: 2             # frames missing from images/ (or dropped from the video): a gap up to this long is
                                # filled with the nearest recorded frame (listed in view.json's "filled"); longer is an error
  min_trajectory_coverage: 0.8  # the phone's trajectory must have a sample for this share of the frames
  max_trajectory_gap_frames: 30 # and no run of frames without a sample longer than this (ends included)

spectacularai:                  # phone folders holding a SpectacularAI recording (data.jsonl, calibration.json,
                                # data.mov/.mp4/.mkv) go through the SDK's VIO in view_ingest (non-commercial SDK)
  min_tracked_ratio: 0.5        # fail the view when the VIO tracks fewer of its frames

sync:
  window: 5                     # frames the laser dot must be seen in (a flash: frames on each side of its drop)
  max_disagreement_frames: 3    # warn when the sheet's start differs from the proposal by more
  max_estimate_gap_frames: 2    # warn when the cue's and the keypoints' offsets differ by more
  min_overlap: 0.3              # offsets tried by the keypoints: the views overlap by at least this share of the shorter
  truncate_px: 20.0             # epipolar distance of a keypoint counted at most this (robust to wrong detections)

keypoints:
  backend: mediapipe            # mediapipe (BlazePose on the frames; the demo's default), simulated (synthetic
                                # captures only: truth projected with noise; controlled tests and the noise sweep),
                                # or import (OpenPose-style JSON in pose-associated/, pose/ or keypoints/, or a COCO
                                # keypoints.json, in each view's folder)
  import_layout: auto           # the imported points' layout: body_25, body_25b, coco_18, coco_17, halpe_26,
                                # wholebody_23, wholebody_133; auto where the count tells (not for 25 points)
  import_person: auto           # several people in a frame: auto (the longest 2D track) or people[i] in every frame
  simulated:
    sigma_px: 3.0
    dropout: 0.05
    swap_frames: 0.02
    seed: 0

register:
  samples: 60                   # frames per view registered into the scene's sparse model (a few per drift knot)
  max_features: 4096
  first_octave: -1              # SIFT's first octave on the phone frames (as scene.colmap.first_octave): on the
                                # demo, 0 cut the matches per frame 3x and moved the worst camera centre 2.4 -> 5.7 mm
  ratio: 0.8                    # Lowe's ratio test against the scene's descriptors
  max_error_px: 6.0             # RANSAC reprojection threshold for the absolute pose
  min_inliers: 30
  min_registered_ratio: 0.5     # fail the view below this fraction of sampled frames registered
  ransac_threshold_m: 0.15      # trajectory fit: a registered camera centre this close is an inlier
  with_scale: false             # also fit the phone trajectory's scale
  drift_knot_spacing_s: 1.0     # the odometry's drift (centre offset and rotation) is linear between knots this far apart
  drift_smoothness: 0.3         # weight of the drift's second difference against the registered frames
  outlier_m: 0.05               # a registered frame this far from the smooth trajectory (centre) is a wrong registration
  outlier_deg: 1.0              # ... or this far in rotation
  human_weight: 0.1             # two-view human reprojection against scene-point reprojection (px for px)

triangulate:
  min_conf: 0.6                 # a "trusted" 2D keypoint for QC's reprojection figures and refine_cameras' human
                                # term; triangulation itself weights every detection above floor_conf
  floor_conf: 0.01              # a detection below this confidence is treated as missing (MediaPipe gives an
                                # occluded landmark a low visibility but a usable place: 0.1 dropped 4 % of
                                # the demo's joint-frames, 0.01 none, no change on real OpenPose detections)
  gate_px: 20.0                 # a view's detection this far (plus the view's median residual) from the refined
                                # joint disagrees with it and stops pulling it
  sigma_px: 5.0                 # the detector's typical error (px): the reprojection term's unit
  robust_px: 10.0               # scale of the Huber kernel on the reprojection error (px, plus each view's median residual)
  bone_sigma_m: 0.015           # how far a bone's length may stray from its median over the sequence
  accel_sigma_mps2: 20.0        # typical acceleration of a joint (m/s^2): the temporal prior's unit (demo: 40 -> 20 took the keypoints from 22.8 to 20.1 mm)
  start_sigma_m: 0.2            # a weak pull towards the DLT start, for what no detection pins down
  max_gap_s: 0.25               # a joint without two views agreeing for longer than this is dropped
  iterations: 50                # at most; the refinement stops when the cost no longer decreases
  tolerance: 1.0e-3             # relative decrease of the cost that counts as converged

fit:
  device: auto                  # auto (CUDA when present), cpu, cuda
  dtype: auto                   # auto (float64: the normal equations square the fit's condition number), float32, float64
  iterations_stage_a: 20        # Levenberg-Marquardt steps for global orientation and translation (at most)
  iterations_stage_b: 60        # ... for everything (at most; its wide-kernel pass gets half; the demo's 462 frames take 14 and 18)
  tolerance: 2.0e-4             # a stage stops once a step its model predicted well lowers the loss by less than this fraction
  gmm_prior: ""                 # optional SMPLify GMM pose prior (.npz with means, covars, weights); "" = joint limits
  stance:                       # foot contact from the 3D keypoints (heel, big toe; ankle without feet), not the fit:
    speed_on: 0.25              # the fit holds feet still on it, QC measures sliding on it. A contact holds a frame
    speed_off: 0.45             # slower than speed_on (m/s) and lower than height_on (m, above the point's resting
    height_on: 0.08             # height: its median while slow), and lasts before and after it while the point is
    height_off: 0.10            # slower than speed_off and lower than height_off. A detector's heel and toe wander
                                # in height: speed separates stance from swing, height only the clear swing
    smooth_s: 0.05              # positions smoothed over this long (Gaussian sigma) before their speed is taken
    min_s: 0.1                  # shorter contacts are dropped
  weights:
    keypoints3d: 1.0
    reprojection: 0.05
    velocity: 0.0
    acceleration: 30.0
    pose_prior: 10.0
    pose_l2: 0.01
    shape: 0.1
    feet_above_ground: 100.0
    feet_still: 10.0

contact:                        # the paper's contact-marker alignment (align_contact)
  method: closed_form           # closed_form (exact least squares), or gradient_descent (the paper's)
  gate_m: 0.03                  # keep the unaligned result when the feet miss the markers by more (release: 0.03)
  tolerance_m: 0.03             # feet already this close to their markers: keep the registration (a performer
                                # stands on a marker to a few cm; aligning closer fits the stance, not the cameras)
  scan_gate_px: 2.0             # keep the registration when the move would put the scan's matched points
                                # further off than this (median px): the feet, not the cameras, are off
  use_proposed: false           # align with the proposed contacts when the sheet has none
  propose:                      # contact frames proposed from the motion, written beside the annotation
    still_speed_mps: 0.1        # the standing foot (or both feet) slower than this
    near_m: 0.3                 # its point (or both feet's centre) this close to a marker (ground plane)
    min_still_s: 0.15
    window_s: 2.0               # within this long of the sequence's start or end

export:                         # simulator export (export_scene, export_sim) and the MuJoCo replay check
  humanoid:
    kp: 1000.0                  # PD gains of the 69 hinge actuators (N m/rad, N m s/rad)
    kd: 50.0
  colliders:                    # MuJoCo collides each mesh geom as its convex hull
    method: coacd               # coacd (CoACD per tile, as the release), or slabs (flat patches, ~15x faster, 8 mm proud)
    target_faces: 20000         # the mesh is decimated to this first
    tile_m: 1.5                 # decomposed tile by tile, so no hull bridges floor and walls
    coacd: {thickness_m: 0.03, threshold: 0.03, resolution: 1000, mcts_iterations: 50, mcts_nodes: 10,
            mcts_max_depth: 2, seed: 0}
    slabs: {flatness_m: 0.03, max_gap_m: 0.15, thickness_m: 0.05, min_part_m: 0.15, noise_m2: 0.005}
  replay:
    contact_margin_m: 0.02      # humanoid-scene pairs closer than this are examined
    touch_m: 0.01               # a foot this close to the scene touches it
    perturb_m: 0.05             # the perturbed copy for the tracking reward: root noise (m) ...
    perturb_rad: 0.1            # ... and hinge noise (rad), per frame
    seed: 0

overlay:                        # qc/overlay.mp4 per sequence: the fitted body drawn into both views, side by side
  max_height: 720               # each view scaled down to at most this many rows (never up)
  step: 1                       # every step-th synchronised frame (1 = all)
  mesh_alpha: 0.5               # opacity of the body mesh
  crf: 23                       # H.264 quality, 0 (lossless) to 51 (worst)
  preset: veryfast              # x264's speed preset: the demo's video in a third of medium's CPU, no larger at this crf

mono:                           # the paper's monocular baseline (supplementary section 2) on one view; rules/mono.smk
  enabled: false                # on: its eval.json beside the two-view one (eval.json's "monocular"); costs minutes
  view: v1                      # the phone whose video it reconstructs
  stride: 4                     # the scene backend sees every stride-th synchronised frame (the body: every frame)
  chunk:                        # chunks of those frames, each reconstructed in its own scale, chained by Procrustes
    size: 20                    # frames per chunk
    overlap: 6                  # frames shared by adjacent chunks (their depth maps give the corresponding points)
  scene:
    backend: sfm                # sfm (pycolmap per chunk, CPU), or import (<phone folder>/mono/chunk_*.npz of a
                                # pi3/VGGT/DUSt3R run: capture4d/mono/formats.py, README)
    max_features: 2048          # SIFT features per frame (sfm)
    cell_px: 4                  # depth-map cell size in pixels (sfm)
    threshold: 0.02             # Procrustes RANSAC inlier distance, as a fraction of the overlap's spread
    min_confidence: 0.0         # depth cells with confidence at most this are not used
    min_inliers: 0.3            # a chunk boundary where fewer of the shared points agree once aligned is an error
  human:
    backend: fit                # fit (single-view SMPL fit to the 2D keypoints, CPU), or import (<phone folder>/mono/
                                # human.npz of a VIMO/GVHMR/4D-Humans run)
    min_conf: 0.3               # 2D keypoints below this confidence are left out of the fit
    iterations: [40, 150]       # L-BFGS: orientation and position, then the whole body
    prior: 200.0                # weight of the joint-angle prior against the reprojection (px^2 per frame)
  scale:                        # the metric scale, eq. 6: median of point-map depth over body depth
    points: feet                # feet (the soles on the floor: maps of the static scene, such as sfm's) or body
                                # (vertices facing the camera: maps that cover the person, a network's)
    search_px: 64               # nearest map cell with depth within this many pixels of a point's pixel (feet: in its row)
  world:
    threshold_m: 0.3            # into the scan's world: a registered frame of the view this far off is an outlier
