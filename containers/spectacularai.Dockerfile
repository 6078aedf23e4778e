# The capture4d-spectacularai environment (envs/spectacularai.yaml) as a container image, for
# `snakemake --sdm apptainer`. Build: docker build -f containers/spectacularai.Dockerfile -t capture4d/spectacularai:0.1.0 .
# The SpectacularAI SDK is free for non-commercial use only. Versions match uv.lock
# (tests/test_environments.py keeps them in step). Debian's ffmpeg brings ffprobe, which the SDK runs.
FROM python:3.11-slim-bookworm
RUN apt-get update \
 && apt-get install -y --no-install-recommends ffmpeg \
 && rm -rf /var/lib/apt/lists/*
RUN pip install --no-cache-dir numpy==2.4.6 spectacularai==1.54.0
