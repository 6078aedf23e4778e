# Human branch: keypoints, triangulation, the SMPL fit (PyTorch), evaluation.
# Versions match uv.lock (tests/test_environments.py keeps them in step).
name: capture4d-human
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
      - torch==2.15.0
      - matplotlib==3.11.2
      - imageio-ffmpeg==0.8.2
      - tqdm==4.70.1
      - pillow==13.0.0
