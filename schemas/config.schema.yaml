$schema: "https://json-schema.org/draft/2020-12/schema"
title: workflow configuration (config.yaml)
type: object
additionalProperties: false
required: [data_root, sequences, markers, truth_root, demo, body_model, scene, views, spectacularai, sync, keypoints, register, triangulate, fit, contact, export, overlay, mono]
$defs:
  positive: {type: number, exclusiveMinimum: 0}
  count: {type: integer, minimum: 1}
properties:
  data_root: {type: string, minLength: 1}
  sequences: {type: string, minLength: 1}
  markers: {type: string, minLength: 1}
  truth_root: {type: string}
  demo:
    type: object
    additionalProperties: false
    required: [enabled, scene, sequence, seed, scan_frames, duration_s, phone_format, scenes, sequences]
    properties:
      enabled: {type: boolean}
      scene: {type: string, pattern: "^[A-Za-z0-9_][A-Za-z0-9_.-]*$"}
      sequence: {type: string, pattern: "^[A-Za-z0-9_][A-Za-z0-9_.-]*$"}
      seed: {type: integer, minimum: 0}
      scan_frames: {type: integer, minimum: 4}
      duration_s: {oneOf: [{type: "null"}, {$ref: "#/$defs/positive"}]}
      phone_format: {enum: [canonical, spectacular]}
      scenes: {$ref: "#/$defs/count"}
      sequences: {$ref: "#/$defs/count"}
  body_model:
    type: object
    additionalProperties: false
    required: [path]
    properties:
      path: {type: string, minLength: 1}
  scene:
    type: object
    additionalProperties: false
    required: [colmap, tsdf, mesh, heightmap, eval, markers]
    properties:
      colmap:
        type: object
        additionalProperties: false
        required: [matcher, sequential_overlap, min_overlap, max_features, first_octave, min_points_per_image]
        properties:
          matcher: {enum: [exhaustive, sequential, covisible]}
          sequential_overlap: {$ref: "#/$defs/count"}
          min_overlap: {type: number, minimum: 0, maximum: 1}
          max_features: {type: integer, minimum: 256}
          first_octave: {enum: [-1, 0]}
          min_points_per_image: {$ref: "#/$defs/count"}
      tsdf:
        type: object
        additionalProperties: false
        required: [voxel_m, sdf_trunc_m, depth_trunc_indoor_m, depth_trunc_outdoor_m]
        properties:
          voxel_m: {type: number, minimum: 0.002, maximum: 0.2}
          sdf_trunc_m: {$ref: "#/$defs/positive"}
          depth_trunc_indoor_m: {$ref: "#/$defs/positive"}
          depth_trunc_outdoor_m: {$ref: "#/$defs/positive"}
      mesh:
        type: object
        additionalProperties: false
        required: [min_component_m, target_faces]
        properties:
          min_component_m: {type: number, minimum: 0}
          target_faces: {type: integer, minimum: 100}
      heightmap:
        type: object
        additionalProperties: false
        required: [cell_m, max_above_floor_m]
        properties:
          cell_m: {$ref: "#/$defs/positive"}
          max_above_floor_m: {$ref: "#/$defs/positive"}
      eval:
        type: object
        additionalProperties: false
        required: [samples]
        properties:
          samples: {type: integer, minimum: 1000}
      markers:
        type: object
        additionalProperties: false
        required: [min_views, max_error_px]
        properties:
          min_views: {type: integer, minimum: 2}
          max_error_px: {$ref: "#/$defs/positive"}
  views:
    type: object
    additionalProperties: false
    required: [scale, jpeg_quality, max_gap_frames, min_trajectory_coverage, max_trajectory_gap_frames]
    properties:
      scale: {type: number, exclusiveMinimum: 0, maximum: 1}
      jpeg_quality: {type: integer, minimum: 50, maximum: 100}
      max_gap_frames: {type: integer, minimum: 0}
      min_trajectory_coverage: {type: number, minimum: 0, maximum: 1}
      max_trajectory_gap_frames: {type: integer, minimum: 0}
  spectacularai:
    type: object
    additionalProperties: false
    required: [min_tracked_ratio]
    properties:
      min_tracked_ratio: {type: number, minimum: 0, maximum: 1}
  sync:
    type: object
    additionalProperties: false
    required: [window, max_disagreement_frames, max_estimate_gap_frames, min_overlap, truncate_px]
    properties:
      window: {$ref: "#/$defs/count"}
      max_disagreement_frames: {type: integer, minimum: 0}
      max_estimate_gap_frames: {type: number, minimum: 0}
      min_overlap: {type: number, exclusiveMinimum: 0, maximum: 1}
      truncate_px: {$ref: "#/$defs/positive"}
  keypoints:
    type: object
    additionalProperties: false
    required: [backend, simulated]
    properties:
      backend: {enum: [simulated, mediapipe, import]}
      import_layout: {enum: [auto, body_25, body_25b, coco_18, coco_17, halpe_26, wholebody_23, wholebody_133]}
      import_person: {oneOf: [{const: auto}, {type: integer, minimum: 0}]}
      simulated:
        type: object
        additionalProperties: false
        required: [sigma_px, dropout, swap_frames, seed]
        properties:
          sigma_px: {type: number, minimum: 0}
          dropout: {type: number, minimum: 0, maximum: 1}
          swap_frames: {type: number, minimum: 0, maximum: 1}
          seed: {type: integer, minimum: 0}
  register:
    type: object
    additionalProperties: false
    required: [samples, max_features, first_octave, ratio, max_error_px, min_inliers, min_registered_ratio, ransac_threshold_m,
               with_scale, drift_knot_spacing_s, drift_smoothness, outlier_m, outlier_deg, human_weight]
    properties:
      samples: {type: integer, minimum: 3}
      max_features: {type: integer, minimum: 256}
      first_octave: {enum: [-1, 0]}
      ratio: {type: number, exclusiveMinimum: 0, maximum: 1}
      max_error_px: {$ref: "#/$defs/positive"}
      min_inliers: {type: integer, minimum: 6}
      min_registered_ratio: {type: number, minimum: 0, maximum: 1}
      ransac_threshold_m: {$ref: "#/$defs/positive"}
      with_scale: {type: boolean}
      drift_knot_spacing_s: {$ref: "#/$defs/positive"}
      drift_smoothness: {type: number, minimum: 0}
      outlier_m: {$ref: "#/$defs/positive"}
      outlier_deg: {$ref: "#/$defs/positive"}
      human_weight: {type: number, minimum: 0}
  triangulate:
    type: object
    additionalProperties: false
    required: [min_conf, floor_conf, gate_px, sigma_px, robust_px, bone_sigma_m, accel_sigma_mps2,
               start_sigma_m, max_gap_s, iterations, tolerance]
    properties:
      min_conf: {type: number, minimum: 0, maximum: 1}
      floor_conf: {type: number, minimum: 0, exclusiveMaximum: 1}
      gate_px: {$ref: "#/$defs/positive"}
      sigma_px: {$ref: "#/$defs/positive"}
      robust_px: {$ref: "#/$defs/positive"}
      bone_sigma_m: {$ref: "#/$defs/positive"}
      accel_sigma_mps2: {$ref: "#/$defs/positive"}
      start_sigma_m: {$ref: "#/$defs/positive"}
      max_gap_s: {type: number, minimum: 0}
      iterations: {type: integer, minimum: 1}
      tolerance: {$ref: "#/$defs/positive"}
  fit:
    type: object
    additionalProperties: false
    required: [device, dtype, iterations_stage_a, iterations_stage_b, tolerance, gmm_prior, stance, weights]
    properties:
      device: {enum: [auto, cpu, cuda]}
      dtype: {enum: [auto, float32, float64]}
      iterations_stage_a: {type: integer, minimum: 1}
      iterations_stage_b: {type: integer, minimum: 2}
      tolerance: {type: number, minimum: 0}
      gmm_prior: {type: string}
      stance:
        type: object
        additionalProperties: false
        required: [speed_on, speed_off, height_on, height_off, smooth_s, min_s]
        properties:
          speed_on: {$ref: "#/$defs/positive"}
          speed_off: {$ref: "#/$defs/positive"}
          height_on: {$ref: "#/$defs/positive"}
          height_off: {$ref: "#/$defs/positive"}
          smooth_s: {type: number, minimum: 0}
          min_s: {type: number, minimum: 0}
      weights:
        type: object
        additionalProperties: false
        required: [keypoints3d, reprojection, velocity, acceleration, pose_prior, pose_l2, shape, feet_above_ground,
                   feet_still]
        properties:
          keypoints3d: {type: number, minimum: 0}
          reprojection: {type: number, minimum: 0}
          velocity: {type: number, minimum: 0}
          acceleration: {type: number, minimum: 0}
          pose_prior: {type: number, minimum: 0}
          pose_l2: {type: number, minimum: 0}
          shape: {type: number, minimum: 0}
          feet_above_ground: {type: number, minimum: 0}
          feet_still: {type: number, minimum: 0}
  contact:
    type: object
    additionalProperties: false
    required: [method, gate_m, tolerance_m, scan_gate_px, use_proposed, propose]
    properties:
      method: {enum: [closed_form, gradient_descent]}
      gate_m: {$ref: "#/$defs/positive"}
      tolerance_m: {type: number, minimum: 0}
      scan_gate_px: {$ref: "#/$defs/positive"}
      use_proposed: {type: boolean}
      propose:
        type: object
        additionalProperties: false
        required: [still_speed_mps, near_m, min_still_s, window_s]
        properties:
          still_speed_mps: {$ref: "#/$defs/positive"}
          near_m: {$ref: "#/$defs/positive"}
          min_still_s: {type: number, minimum: 0}
          window_s: {$ref: "#/$defs/positive"}
  export:
    type: object
    additionalProperties: false
    required: [humanoid, colliders, replay]
    properties:
      humanoid:
        type: object
        additionalProperties: false
        required: [kp, kd]
        properties:
          kp: {$ref: "#/$defs/positive"}
          kd: {type: number, minimum: 0}
      colliders:
        type: object
        additionalProperties: false
        required: [method, target_faces, tile_m, coacd, slabs]
        properties:
          method: {enum: [coacd, slabs]}
          target_faces: {type: integer, minimum: 100}
          tile_m: {$ref: "#/$defs/positive"}
          coacd:
            type: object
            additionalProperties: false
            required: [thickness_m, threshold, resolution, mcts_iterations, mcts_nodes, mcts_max_depth, seed]
            properties:
              thickness_m: {$ref: "#/$defs/positive"}
              threshold: {type: number, exclusiveMinimum: 0, maximum: 1}
              resolution: {$ref: "#/$defs/count"}
              mcts_iterations: {$ref: "#/$defs/count"}
              mcts_nodes: {$ref: "#/$defs/count"}
              mcts_max_depth: {$ref: "#/$defs/count"}
              seed: {type: integer, minimum: 0}
          slabs:
            type: object
            additionalProperties: false
            required: [flatness_m, max_gap_m, thickness_m, min_part_m, noise_m2]
            properties:
              flatness_m: {$ref: "#/$defs/positive"}
              max_gap_m: {$ref: "#/$defs/positive"}
              thickness_m: {$ref: "#/$defs/positive"}
              min_part_m: {type: number, minimum: 0}
              noise_m2: {type: number, minimum: 0}
      replay:
        type: object
        additionalProperties: false
        required: [contact_margin_m, touch_m, perturb_m, perturb_rad, seed]
        properties:
          contact_margin_m: {$ref: "#/$defs/positive"}
          touch_m: {$ref: "#/$defs/positive"}
          perturb_m: {type: number, minimum: 0}
          perturb_rad: {type: number, minimum: 0}
          seed: {type: integer, minimum: 0}
  overlay:
    type: object
    additionalProperties: false
    required: [max_height, step, mesh_alpha, crf, preset]
    properties:
      max_height: {type: integer, minimum: 16}
      step: {$ref: "#/$defs/count"}
      mesh_alpha: {type: number, minimum: 0, maximum: 1}
      crf: {type: integer, minimum: 0, maximum: 51}
      preset: {enum: [ultrafast, superfast, veryfast, faster, fast, medium, slow, slower, veryslow]}
  mono:
    type: object
    additionalProperties: false
    required: [enabled, view, stride, chunk, scene, human, scale, world]
    properties:
      enabled: {type: boolean}
      view: {enum: [v1, v2]}
      stride: {$ref: "#/$defs/count"}
      chunk:
        type: object
        additionalProperties: false
        required: [size, overlap]
        properties:
          size: {type: integer, minimum: 3}
          overlap: {type: integer, minimum: 1}
      scene:
        type: object
        additionalProperties: false
        required: [backend, max_features, cell_px, threshold, min_confidence, min_inliers]
        properties:
          backend: {enum: [sfm, import]}
          max_features: {type: integer, minimum: 100}
          cell_px: {$ref: "#/$defs/count"}
          threshold: {$ref: "#/$defs/positive"}
          min_confidence: {type: number, minimum: 0, maximum: 1}
          min_inliers: {type: number, minimum: 0, maximum: 1}
      human:
        type: object
        additionalProperties: false
        required: [backend, min_conf, iterations, prior]
        properties:
          backend: {enum: [fit, import]}
          min_conf: {type: number, minimum: 0, maximum: 1}
          iterations: {type: array, items: {$ref: "#/$defs/count"}, minItems: 2, maxItems: 2}
          prior: {type: number, minimum: 0}
      scale:
        type: object
        additionalProperties: false
        required: [points, search_px]
        properties:
          points: {enum: [body, feet]}
          search_px: {type: number, minimum: 0}
      world:
        type: object
        additionalProperties: false
        required: [threshold_m]
        properties:
          threshold_m: {$ref: "#/$defs/positive"}
