$schema: "https://json-schema.org/draft/2020-12/schema"
title: workflow configuration
description: >-
  The one source of every configuration key: its type, default and meaning. config.yaml gives the
  keys without a default (the paths and whether to generate the demo); every other key takes its
  default unless a --configfile or --config sets it. The docs' configuration reference is made
  from this file.
type: object
additionalProperties: false
required: [data_root, sequences, markers, truth_root, demo]
$defs:
  positive: {type: number, exclusiveMinimum: 0}
  count: {type: integer, minimum: 1}
  name: {type: string, pattern: "^[A-Za-z0-9_][A-Za-z0-9_.-]*$"}
properties:
  data_root:
    type: string
    minLength: 1
    description: >-
      The inputs in the canonical layout: `<data_root>/<scene>/scene/` (the scan) and
      `<data_root>/<scene>/<sequence>/v1/`, `v2/` (the phones).
  sequences:
    type: string
    minLength: 1
    description: The sequence sheet, one row per sequence (see Inputs).
  markers:
    type: string
    minLength: 1
    description: >-
      Optional surveyed contact markers per scene (`scene id x y z`). Where the file exists, its
      markers win over those detected in the scan.
  truth_root:
    type: string
    description: >-
      Ground truth of synthetic captures, `<truth_root>/<scene>/...`, read only by the evaluation
      rules; `""` when there is none.

  demo:
    type: object
    additionalProperties: false
    required: [enabled]
    description: The built-in demo capture (rule demo_capture).
    properties:
      enabled:
        type: boolean
        description: >-
          Generate the demo capture into `data_root` and `truth_root` (it overwrites the sheet there)
          and process it.
      scene:
        $ref: "#/$defs/name"
        default: demo
        description: The first demo room's name; further rooms are numbered (demo1, demo2, ...).
      sequence:
        $ref: "#/$defs/name"
        default: seq0
        description: The first sequence's name in each room; further sequences are numbered (seq1, ...).
      seed:
        type: integer
        minimum: 0
        default: 0
        description: Seed of everything random in the demo (textures, motion, phones, sensor noise).
      scan_frames:
        type: integer
        minimum: 4
        default: 48
        description: RGB-D keyframes of each room's scan.
      duration_s:
        oneOf: [{type: "null"}, {$ref: "#/$defs/positive"}]
        default: null
        description: Cut every performance to this many seconds (quick runs and tests); null plays the whole script.
      phone_format:
        enum: [canonical, spectacular]
        default: canonical
        description: >-
          How the phones are written: `canonical` (`images/`, `intrinsics.json`, `trajectory.json`) or
          `spectacular`, a SpectacularAI recording per phone (video, IMU, calibration), read through the
          SDK's VIO by view_ingest.
      scenes:
        $ref: "#/$defs/count"
        default: 1
        description: A demo dataset of this many rooms, each a little larger than the last.
      sequences:
        $ref: "#/$defs/count"
        default: 1
        description: Sequences per room, each with its own motion, markers, performer and phones.

  body_model:
    type: object
    additionalProperties: false
    default: {}
    description: The SMPL body model every human stage uses.
    properties:
      path:
        type: string
        minLength: 1
        default: standin
        description: >-
          `standin` (the built-in stand-in in SMPL's layout) or the path of your `SMPL_NEUTRAL.pkl` or
          `.npz`, which SMPL's licence does not let the project ship.

  scene:
    type: object
    additionalProperties: false
    default: {}
    description: The scene branch, once per scene.
    properties:
      colmap:
        type: object
        additionalProperties: false
        default: {}
        description: The scan's sparse model (rule scene_colmap).
        properties:
          matcher:
            enum: [exhaustive, sequential, covisible]
            default: exhaustive
            description: >-
              Which image pairs are matched: all of them (`exhaustive`), each with its
              `sequential_overlap` successors (`sequential`, for long scans), or only the pairs whose
              poses and depth see a common surface (`covisible`).
          sequential_overlap:
            $ref: "#/$defs/count"
            default: 10
            description: "`sequential`: the successors each image is matched with."
          min_overlap:
            type: number
            minimum: 0
            maximum: 1
            default: 0.01
            description: "`covisible`: a pair is matched when each image sees this share of the other's depth."
          max_features:
            type: integer
            minimum: 256
            default: 4096
            description: SIFT features per scan image.
          first_octave:
            enum: [-1, 0]
            default: 0
            description: >-
              SIFT's first octave on the scan images: 0 finds features on the images as they are, -1
              (COLMAP's default) on each image doubled first (more, smaller features, several times
              the time).
          min_points_per_image:
            $ref: "#/$defs/count"
            default: 20
            description: A scan image counts as registered when it observes this many triangulated points.
      tsdf:
        type: object
        additionalProperties: false
        default: {}
        description: TSDF fusion of the scan's depth (rule scene_tsdf).
        properties:
          voxel_m:
            type: number
            minimum: 0.002
            maximum: 0.2
            default: 0.01
            description: Voxel size (the release's default; 0.02 for a fast run).
          sdf_trunc_m:
            $ref: "#/$defs/positive"
            default: 0.1
            description: Truncation of the signed distance; at least twice `voxel_m`.
          depth_trunc_indoor_m:
            $ref: "#/$defs/positive"
            default: 4.0
            description: Depth beyond this is not fused, in scenes the sheet marks indoor.
          depth_trunc_outdoor_m:
            $ref: "#/$defs/positive"
            default: 5.0
            description: Depth beyond this is not fused, in outdoor scenes.
      mesh:
        type: object
        additionalProperties: false
        default: {}
        description: Clean-up and decimation of the fused mesh (rule scene_mesh).
        properties:
          min_component_m:
            type: number
            minimum: 0
            default: 0.2
            description: Connected pieces whose bounding-box diagonal is shorter are removed.
          target_faces:
            type: integer
            minimum: 100
            default: 200000
            description: Quadric edge-collapse decimation to this many faces (`mesh.ply`).
      heightmap:
        type: object
        additionalProperties: false
        default: {}
        description: The height map of the simplified mesh (rule scene_mesh).
        properties:
          cell_m:
            $ref: "#/$defs/positive"
            default: 0.05
            description: Grid spacing of the height map (the highest surface per cell).
          max_above_floor_m:
            $ref: "#/$defs/positive"
            default: 2.0
            description: Surfaces higher than this above the floor (ceilings, lamps) are left out.
      eval:
        type: object
        additionalProperties: false
        default: {}
        description: Mesh accuracy against ground truth (rule scene_eval).
        properties:
          samples:
            type: integer
            minimum: 1000
            default: 200000
            description: Points sampled on each mesh for chamfer distance and F-score.
      markers:
        type: object
        additionalProperties: false
        default: {}
        description: ArUco (`DICT_4X4_50`) contact markers found in the scan's images (rule scene_markers).
        properties:
          min_views:
            type: integer
            minimum: 2
            default: 3
            description: Images that must see a marker for it to be triangulated.
          max_error_px:
            $ref: "#/$defs/positive"
            default: 2.0
            description: An image whose view of the marker's corners reprojects worse than this is dropped.

  views:
    type: object
    additionalProperties: false
    default: {}
    description: Each phone's frames and trajectory (rules view_frames, view_trajectory).
    properties:
      scale:
        type: number
        exclusiveMinimum: 0
        maximum: 1
        default: 1.0
        description: The upright frames are scaled by this (1.0 keeps the recorded size).
      jpeg_quality:
        type: integer
        minimum: 50
        maximum: 100
        default: 92
        description: JPEG quality of the stored frames.
      max_gap_frames:
        type: integer
        minimum: 0
        default: 2
        description: >-
          Frames missing from `images/` or dropped from the video: a gap up to this long is filled with
          the nearest recorded frame (listed in `view.json`'s `filled`); a longer one is an error.
      min_trajectory_coverage:
        type: number
        minimum: 0
        maximum: 1
        default: 0.8
        description: The phone's trajectory must have a sample for this share of the frames.
      max_trajectory_gap_frames:
        type: integer
        minimum: 0
        default: 30
        description: ... and no run of frames without a sample longer than this (the ends included).

  spectacularai:
    type: object
    additionalProperties: false
    default: {}
    description: >-
      Phone folders holding a SpectacularAI recording go through the SDK's VIO (rule view_ingest;
      the SDK is free for non-commercial use only).
    properties:
      min_tracked_ratio:
        type: number
        minimum: 0
        maximum: 1
        default: 0.5
        description: The view fails when the VIO tracks fewer of its frames.

  sync:
    type: object
    additionalProperties: false
    default: {}
    description: Synchronisation of the two phones (rule sync_views).
    properties:
      window:
        $ref: "#/$defs/count"
        default: 5
        description: Frames the laser dot must be seen in (for a flash, frames on each side of its drop).
      max_disagreement_frames:
        type: integer
        minimum: 0
        default: 3
        description: Warn (and QC warns) when the sheet's start differs from the proposal by more.
      max_estimate_gap_frames:
        type: number
        minimum: 0
        default: 2
        description: Warn when the cue's and the keypoints' offsets differ by more.
      min_overlap:
        type: number
        exclusiveMinimum: 0
        maximum: 1
        default: 0.3
        description: Offsets the keypoints estimate tries overlap the views by at least this share of the shorter.
      truncate_px:
        $ref: "#/$defs/positive"
        default: 20.0
        description: A keypoint's epipolar distance counts at most this much (robust to wrong detections).

  keypoints:
    type: object
    additionalProperties: false
    default: {}
    description: The 2D keypoint detector per view (rule keypoints_2d).
    properties:
      backend:
        enum: [mediapipe, simulated, import]
        default: mediapipe
        description: >-
          `mediapipe`: MediaPipe BlazePose on the frames (the demo's default). `simulated`: synthetic
          captures only, the true keypoints projected with noise (controlled tests). `import`:
          OpenPose-style JSON in the view folder's `pose-associated/`, `pose/` or `keypoints/`, or a
          COCO `keypoints.json`.
      import_layout:
        enum: [auto, body_25, body_25b, coco_18, coco_17, halpe_26, wholebody_23, wholebody_133]
        default: auto
        description: >-
          The imported points' layout; `auto` picks it by the number of points, except for 25 points
          (name `body_25` or `body_25b`).
      import_person:
        oneOf: [{const: auto}, {type: integer, minimum: 0}]
        default: auto
        description: "Several people in a frame: `auto` keeps the longest 2D track, an index `i` keeps `people[i]`."
      simulated:
        type: object
        additionalProperties: false
        default: {}
        description: The simulated detector's errors.
        properties:
          sigma_px:
            type: number
            minimum: 0
            default: 3.0
            description: Gaussian pixel noise.
          dropout:
            type: number
            minimum: 0
            maximum: 1
            default: 0.05
            description: Share of keypoints left undetected.
          swap_frames:
            type: number
            minimum: 0
            maximum: 1
            default: 0.02
            description: Share of frames with left and right exchanged.
          seed:
            type: integer
            minimum: 0
            default: 0
            description: Seed of the noise.

  register:
    type: object
    additionalProperties: false
    default: {}
    description: Each phone registered into the scene's sparse model (rule register_views).
    properties:
      samples:
        type: integer
        minimum: 3
        default: 60
        description: Frames per view registered into the sparse model, spread over the whole recording.
      max_features:
        type: integer
        minimum: 256
        default: 4096
        description: SIFT features per phone frame (outside the person's box).
      first_octave:
        enum: [-1, 0]
        default: -1
        description: SIFT's first octave on the phone frames (see `scene.colmap.first_octave`).
      ratio:
        type: number
        exclusiveMinimum: 0
        maximum: 1
        default: 0.8
        description: Lowe's ratio test against the scene's descriptors.
      max_error_px:
        $ref: "#/$defs/positive"
        default: 6.0
        description: RANSAC reprojection threshold of the absolute pose.
      min_inliers:
        type: integer
        minimum: 6
        default: 30
        description: A frame registers with at least this many RANSAC inliers.
      min_registered_ratio:
        type: number
        minimum: 0
        maximum: 1
        default: 0.5
        description: The view fails below this share of its sampled frames registered (and QC warns).
      ransac_threshold_m:
        $ref: "#/$defs/positive"
        default: 0.15
        description: The trajectory fit counts a registered camera centre this close as an inlier.
      with_scale:
        type: boolean
        default: false
        description: Also fit the phone trajectory's scale.
      drift_knot_spacing_s:
        $ref: "#/$defs/positive"
        default: 1.0
        description: The odometry's drift (centre offset and rotation) is linear between knots this far apart.
      drift_smoothness:
        type: number
        minimum: 0
        default: 0.3
        description: Weight of the drift's second difference against the registered frames.
      outlier_m:
        $ref: "#/$defs/positive"
        default: 0.05
        description: A registered frame this far from the smooth trajectory (centre) is a wrong registration.
      outlier_deg:
        $ref: "#/$defs/positive"
        default: 1.0
        description: ... or this far in rotation.

  refine:
    type: object
    additionalProperties: false
    default: {}
    description: Both phones' trajectories refined together (rule refine_cameras).
    properties:
      drift_smoothness:
        type: number
        minimum: 0
        default: 0.3
        description: Weight of the drift's second difference in the refinement.
      human_weight:
        type: number
        minimum: 0
        default: 0.1
        description: Weight of the two-view human reprojection against the scene points' (pixel for pixel).
      min_conf:
        type: number
        minimum: 0
        maximum: 1
        default: 0.6
        description: 2D keypoints at least this confident enter the human term.

  triangulate:
    type: object
    additionalProperties: false
    default: {}
    description: 3D keypoints from both views (rule triangulate).
    properties:
      floor_conf:
        type: number
        minimum: 0
        exclusiveMaximum: 1
        default: 0.01
        description: >-
          A detection below this confidence is missing; every other one is weighted by its confidence
          (MediaPipe gives an occluded landmark a low visibility but a usable place).
      gate_px:
        $ref: "#/$defs/positive"
        default: 20.0
        description: >-
          A view's detection this far (plus the view's median residual) from the refined joint
          disagrees with it and stops pulling it.
      sigma_px:
        $ref: "#/$defs/positive"
        default: 5.0
        description: The detector's typical error, the reprojection term's unit.
      robust_px:
        $ref: "#/$defs/positive"
        default: 10.0
        description: Scale of the Huber kernel on the reprojection error (plus each view's median residual).
      bone_sigma_m:
        $ref: "#/$defs/positive"
        default: 0.015
        description: How far a bone's length may stray from its median over the sequence.
      accel_sigma_mps2:
        $ref: "#/$defs/positive"
        default: 20.0
        description: A joint's typical acceleration, the temporal prior's unit.
      start_sigma_m:
        $ref: "#/$defs/positive"
        default: 0.2
        description: A weak pull towards the per-frame DLT, for what no detection pins down.
      max_gap_s:
        type: number
        minimum: 0
        default: 0.25
        description: A joint without two views agreeing for longer than this is dropped.
      iterations:
        type: integer
        minimum: 1
        default: 50
        description: Refinement steps at most; it stops once the cost no longer decreases.
      tolerance:
        $ref: "#/$defs/positive"
        default: 1.0e-3
        description: A relative decrease of the cost below this counts as converged.

  fit:
    type: object
    additionalProperties: false
    default: {}
    description: The SMPL fit over the whole sequence (rule fit_body).
    properties:
      device:
        enum: [auto, cpu, cuda]
        default: auto
        description: "`auto`: CUDA where PyTorch sees a GPU (fit_body then asks a cluster for one), else the CPU."
      dtype:
        enum: [auto, float32, float64]
        default: auto
        description: "`auto` is float64: the normal equations square the fit's condition number."
      iterations_stage_a:
        type: integer
        minimum: 1
        default: 20
        description: Levenberg-Marquardt steps at most for global orientation and translation.
      iterations_stage_b:
        type: integer
        minimum: 2
        default: 60
        description: ... for all parameters (its wide-kernel pass gets half).
      tolerance:
        type: number
        minimum: 0
        default: 2.0e-4
        description: A stage stops once a step its model predicted well lowers the loss by less than this fraction.
      gmm_prior:
        type: string
        default: ""
        description: An SMPLify GMM pose prior (`.npz` with means, covars, weights); `""` uses the joint limits.
      stance:
        type: object
        additionalProperties: false
        default: {}
        description: >-
          Foot contact found from the 3D keypoints (heel and big toe, or the ankle without feet), not
          from the fit: the fit holds feet still on it. A contact holds a frame slower than `speed_on`
          and lower than `height_on` above the point's resting height (its median while slow), and
          lasts before and after it while the point stays slower than `speed_off` and lower than
          `height_off`.
        properties:
          speed_on:
            $ref: "#/$defs/positive"
            default: 0.25
            description: Speed (m/s) below which a low foot point enters contact.
          speed_off:
            $ref: "#/$defs/positive"
            default: 0.45
            description: Speed (m/s) a contact lasts below.
          height_on:
            $ref: "#/$defs/positive"
            default: 0.08
            description: Height (m) above the resting height below which a slow point enters contact.
          height_off:
            $ref: "#/$defs/positive"
            default: 0.10
            description: Height (m) a contact lasts below.
          smooth_s:
            type: number
            minimum: 0
            default: 0.05
            description: Positions are smoothed over this long (Gaussian sigma) before their speed is taken.
          min_s:
            type: number
            minimum: 0
            default: 0.1
            description: Shorter contacts are dropped.
      weights:
        type: object
        additionalProperties: false
        default: {}
        description: Weights of the fit's terms.
        properties:
          keypoints3d: {type: number, minimum: 0, default: 1.0, description: "The triangulated keypoints."}
          reprojection: {type: number, minimum: 0, default: 0.05, description: "Each view's 2D keypoints."}
          velocity: {type: number, minimum: 0, default: 0.0, description: "Joint velocity."}
          acceleration: {type: number, minimum: 0, default: 30.0, description: "Joint acceleration."}
          pose_prior: {type: number, minimum: 0, default: 10.0, description: "The joint limits (or the GMM prior)."}
          pose_l2: {type: number, minimum: 0, default: 0.01, description: "Small joint angles."}
          shape: {type: number, minimum: 0, default: 0.1, description: "Small shape coefficients."}
          feet_above_ground: {type: number, minimum: 0, default: 100.0, description: "No foot below the scene's surface."}
          feet_still: {type: number, minimum: 0, default: 10.0, description: "Feet still while in contact."}

  contact:
    type: object
    additionalProperties: false
    default: {}
    description: The paper's contact-marker alignment (rule align_contact).
    properties:
      method:
        enum: [closed_form, gradient_descent]
        default: closed_form
        description: Exact least squares, or the paper's gradient descent.
      gate_m:
        $ref: "#/$defs/positive"
        default: 0.03
        description: Keep the unaligned result when the feet still miss the markers by more (the release's 0.03; QC warns too).
      tolerance_m:
        type: number
        minimum: 0
        default: 0.03
        description: >-
          Feet already this close to their markers keep the registration: a performer stands on a
          marker to a few centimetres, so aligning closer fits the stance, not the cameras.
      scan_gate_px:
        $ref: "#/$defs/positive"
        default: 2.0
        description: >-
          Keep the registration when the move would put the scan points the registered frames matched
          further off than this (median px): the feet, not the cameras, are off.
      use_proposed:
        type: boolean
        default: false
        description: Align with the proposed contacts when the sheet has none.
      propose:
        type: object
        additionalProperties: false
        default: {}
        description: Contact frames proposed from the motion, written beside the annotation.
        properties:
          still_speed_mps:
            $ref: "#/$defs/positive"
            default: 0.1
            description: The standing foot (or both feet) slower than this.
          near_m:
            $ref: "#/$defs/positive"
            default: 0.3
            description: Its point (or both feet's centre) this close to a marker, in the ground plane.
          min_still_s:
            type: number
            minimum: 0
            default: 0.15
            description: Still for at least this long.
          window_s:
            $ref: "#/$defs/positive"
            default: 2.0
            description: Within this long of the sequence's start or end.

  qc:
    type: object
    additionalProperties: false
    default: {}
    description: >-
      Each sequence's quality checks (rule qc): a check warns beyond its threshold, and the captions
      of the report state them. The checks also use `register.min_registered_ratio`,
      `refine.min_conf` (the keypoints counted in reprojection errors), `sync.max_disagreement_frames`
      and `contact.gate_m`.
    properties:
      max_registration_px:
        $ref: "#/$defs/positive"
        default: 2.0
        description: Median reprojection of the scene points over a view's whole trajectory.
      max_reprojection_px:
        $ref: "#/$defs/positive"
        default: 8.0
        description: Median reprojection of the fitted body's keypoints per view.
      max_foot_sliding_mm:
        $ref: "#/$defs/positive"
        default: 5.0
        description: Mean per-frame displacement of foot points in contact.

  export:
    type: object
    additionalProperties: false
    default: {}
    description: The simulator exports (rules export_scene, export_sim) and the MuJoCo replay check (replay_sim).
    properties:
      humanoid:
        type: object
        additionalProperties: false
        default: {}
        description: The humanoid MJCF.
        properties:
          kp:
            $ref: "#/$defs/positive"
            default: 1000.0
            description: Proportional gain of the 69 hinge actuators (N m/rad).
          kd:
            type: number
            minimum: 0
            default: 50.0
            description: Derivative gain (N m s/rad).
      colliders:
        type: object
        additionalProperties: false
        default: {}
        description: The scene's convex colliders (MuJoCo collides each mesh geom as its convex hull).
        properties:
          method:
            enum: [coacd, slabs]
            default: coacd
            description: "`coacd`: CoACD per tile, as the release. `slabs`: flat patches, much faster, a little proud of the surface."
          target_faces:
            type: integer
            minimum: 100
            default: 20000
            description: The mesh is decimated to this first.
          tile_m:
            $ref: "#/$defs/positive"
            default: 1.5
            description: Decomposed tile by tile, so that no hull bridges floor and walls.
          coacd:
            type: object
            additionalProperties: false
            default: {}
            description: "`coacd`'s own settings."
            properties:
              thickness_m: {$ref: "#/$defs/positive", default: 0.03, description: "Each tile is closed into a shell this thick behind the surface."}
              threshold: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.03, description: "CoACD's concavity threshold."}
              resolution: {$ref: "#/$defs/count", default: 1000, description: "CoACD's sampling resolution."}
              mcts_iterations: {$ref: "#/$defs/count", default: 50, description: "CoACD's tree search iterations."}
              mcts_nodes: {$ref: "#/$defs/count", default: 10, description: "CoACD's tree search nodes."}
              mcts_max_depth: {$ref: "#/$defs/count", default: 2, description: "CoACD's tree search depth."}
              seed: {type: integer, minimum: 0, default: 0, description: "CoACD's seed."}
          slabs:
            type: object
            additionalProperties: false
            default: {}
            description: "`slabs`' own settings."
            properties:
              flatness_m: {$ref: "#/$defs/positive", default: 0.03, description: "A patch's surface stays within this of its plane."}
              max_gap_m: {$ref: "#/$defs/positive", default: 0.15, description: "Gaps narrower than this are bridged."}
              thickness_m: {$ref: "#/$defs/positive", default: 0.05, description: "Each slab's thickness behind the surface."}
              min_part_m: {type: number, minimum: 0, default: 0.15, description: "Patches smaller than this are dropped."}
              noise_m2: {type: number, minimum: 0, default: 0.005, description: "Patches of less area are noise."}
      replay:
        type: object
        additionalProperties: false
        default: {}
        description: The kinematic replay check (rule replay_sim).
        properties:
          contact_margin_m: {$ref: "#/$defs/positive", default: 0.02, description: "Humanoid-scene pairs closer than this are examined."}
          touch_m: {$ref: "#/$defs/positive", default: 0.01, description: "A foot this close to the scene touches it."}
          perturb_m: {type: number, minimum: 0, default: 0.05, description: "The perturbed copy for the tracking reward: root noise (m, per frame)."}
          perturb_rad: {type: number, minimum: 0, default: 0.1, description: "... and hinge noise (rad, per frame)."}
          seed: {type: integer, minimum: 0, default: 0, description: "Seed of the perturbation."}

  overlay:
    type: object
    additionalProperties: false
    default: {}
    description: "`qc/overlay.mp4`: the fitted body drawn into both views, side by side (rule overlay_video)."
    properties:
      max_height:
        type: integer
        minimum: 16
        default: 720
        description: Each view is scaled down to at most this many rows (never up).
      step:
        $ref: "#/$defs/count"
        default: 1
        description: Every step-th synchronised frame (1 draws all).
      mesh_alpha:
        type: number
        minimum: 0
        maximum: 1
        default: 0.5
        description: Opacity of the body mesh.
      crf:
        type: integer
        minimum: 0
        maximum: 51
        default: 23
        description: H.264 quality, 0 (lossless) to 51 (worst).
      preset:
        enum: [ultrafast, superfast, veryfast, faster, fast, medium, slow, slower, veryslow]
        default: veryfast
        description: x264's speed preset.

  mono:
    type: object
    additionalProperties: false
    default: {}
    description: The paper's monocular baseline (supplementary section 2) on one view (rules mono_*).
    properties:
      enabled:
        type: boolean
        default: false
        description: Put its evaluation beside the two-view one in `eval.json` (it costs minutes); the target mono_all builds it either way.
      view:
        enum: [v1, v2]
        default: v1
        description: The phone whose video it reconstructs.
      stride:
        $ref: "#/$defs/count"
        default: 4
        description: "The scene backend sees every stride-th synchronised frame (the body: every frame)."
      chunk:
        type: object
        additionalProperties: false
        default: {}
        description: Chunks of those frames, each reconstructed in its own scale, chained by Procrustes.
        properties:
          size: {type: integer, minimum: 3, default: 20, description: "Frames per chunk."}
          overlap: {type: integer, minimum: 1, default: 6, description: "Frames shared by adjacent chunks."}
      scene:
        type: object
        additionalProperties: false
        default: {}
        description: Cameras and depth maps per chunk (rule mono_scene) and their chaining (mono_align).
        properties:
          backend:
            enum: [sfm, import]
            default: sfm
            description: "`sfm`: pycolmap per chunk on the CPU. `import`: `<phone folder>/mono/chunk_*.npz` of a pi3, VGGT or DUSt3R run."
          max_features: {type: integer, minimum: 100, default: 2048, description: "`sfm`: SIFT features per frame."}
          cell_px: {$ref: "#/$defs/count", default: 4, description: "`sfm`: depth-map cell size in pixels."}
          threshold: {$ref: "#/$defs/positive", default: 0.02, description: "Procrustes RANSAC inlier distance, as a share of the overlap's spread."}
          min_confidence: {type: number, minimum: 0, maximum: 1, default: 0.0, description: "Depth cells with at most this confidence are not used."}
          min_inliers: {type: number, minimum: 0, maximum: 1, default: 0.3, description: "A chunk boundary where fewer of the shared points agree once aligned is an error."}
      human:
        type: object
        additionalProperties: false
        default: {}
        description: SMPL per frame in the view's camera (rule mono_human).
        properties:
          backend:
            enum: [fit, import]
            default: fit
            description: "`fit`: a single-view fit to the 2D keypoints on the CPU. `import`: `<phone folder>/mono/human.npz` of a VIMO, GVHMR or 4D-Humans run."
          min_conf: {type: number, minimum: 0, maximum: 1, default: 0.3, description: "2D keypoints below this confidence are left out of the fit."}
          iterations:
            type: array
            items: {$ref: "#/$defs/count"}
            minItems: 2
            maxItems: 2
            default: [40, 150]
            description: "L-BFGS iterations: orientation and position, then the whole body."
          prior: {type: number, minimum: 0, default: 200.0, description: "Weight of the joint-angle prior against the reprojection (px² per frame)."}
      scale:
        type: object
        additionalProperties: false
        default: {}
        description: "The metric scale, eq. 6: the median of point-map depth over body depth."
        properties:
          points:
            enum: [body, feet]
            default: feet
            description: "`feet`: the soles on the floor (maps of the static scene, such as sfm's). `body`: vertices facing the camera (maps that cover the person, a network's)."
          search_px: {type: number, minimum: 0, default: 64, description: "The nearest map cell with depth within this many pixels of a point's pixel (feet: in its row)."}
      world:
        type: object
        additionalProperties: false
        default: {}
        description: Into the scan's world.
        properties:
          threshold_m: {$ref: "#/$defs/positive", default: 0.3, description: "A registered frame of the view this far off is an outlier."}
