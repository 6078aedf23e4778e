# Scene branch and views: COLMAP (pycolmap), TSDF fusion (Open3D), meshing (pymeshlab), frames and sync plots.
# Versions match uv.lock (tests/test_environments.py keeps them in step).
name: capture4d-scene
channels: [conda-forge]
dependencies:
  - python=3.11
  - pip
  - pip:
      - numpy==2.4.6
      - scipy==1.17.1
      - opencv-python-headless==5.1.0.95
      - jsonschema==4.26.0
      - pyyaml==6.0.4
      - open3d==0.19.0
      - pycolmap==4.2.1
      - pymeshlab==2025.7.post1
      - matplotlib==3.11.2
      - pillow==13.0.0
