# SpectacularAI recordings (view_ingest): the SpectacularAI SDK's VIO (free for non-commercial
# use only) and Debian's/conda-forge's ffmpeg with ffprobe, which the SDK runs to decode videos.
# Versions match uv.lock (tests/test_environments.py keeps them in step).
name: capture4d-spectacularai
channels: [conda-forge]
dependencies:
  - python=3.11
  - ffmpeg
  - pip
  - pip:
      - numpy==2.4.6
      - spectacularai==1.54.0
      - opencv-python-headless==5.1.0.95
      - pillow==13.0.0
