# A tiny demo capture that runs end to end in a few minutes on 2 cores (the workflow tests run it):
#   snakemake --cores 2 --configfile .test/config.yaml
# It is merged over config.yaml; every key is described in schemas/config.schema.yaml.
demo:
  scan_frames: 24
  duration_s: 0.5
keypoints:
  backend: simulated
scene:
  colmap: {max_features: 2048}
  tsdf: {voxel_m: 0.03, sdf_trunc_m: 0.09}
  mesh: {target_faces: 20000}
  eval: {samples: 20000}
register:
  samples: 8
  min_inliers: 15
