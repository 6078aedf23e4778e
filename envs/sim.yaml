# Simulator export: humanoid MJCF, scene colliders (CoACD), motion clips, the MuJoCo replay check.
# Versions match uv.lock (tests/test_environments.py keeps them in step).
name: capture4d-sim
channels: [conda-forge]
dependencies:
  - python=3.11
  - pip
  - pip:
      - numpy==2.4.6
      - scipy==1.17.1
      - jsonschema==4.26.0
      - pyyaml==6.0.4
      - open3d==0.19.0
      - torch==2.15.0
      - mujoco==4.0.1
      - coacd==1.0.14
      - opencv-python-headless==5.1.0.95
      - pillow==13.0.0
