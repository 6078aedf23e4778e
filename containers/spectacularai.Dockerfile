# The capture4d-spectacularai environment (envs/spectacularai.yaml) as a container image, for
# `snakemake --sdm apptainer`. Build: containers/build.sh spectacularai (on a local Debian 12 base).
# The SpectacularAI SDK is free for non-commercial use only. Versions match uv.lock
# (tests/test_environments.py keeps them in step). Debian's ffmpeg brings ffprobe, which the SDK runs.
ARG BASE=localhost/capture4d/base:bookworm
FROM ${BASE}
ARG PIP_CERT
RUN apt-get update \
 && apt-get install -y --no-install-recommends ffmpeg \
 && rm -rf /var/lib/apt/lists/*
RUN python3.11 -m venv /opt/capture4d \
 && /opt/capture4d/bin/pip install --no-cache-dir numpy==2.4.6 spectacularai==1.54.0 opencv-python-headless==5.1.0.95 pillow==13.0.0
ENV PATH=/opt/capture4d/bin:$PATH
