# The capture4d-demo environment (envs/demo.yaml) as a container image, for
# `snakemake --sdm apptainer`. Build: containers/build.sh demo (on a local Debian 12 base).
# Versions match uv.lock (tests/test_environments.py keeps them in step).
ARG BASE=localhost/capture4d/base:bookworm
FROM ${BASE}
ARG PIP_CERT
RUN apt-get update \
 && apt-get install -y --no-install-recommends libgl1 libegl1 libgomp1 libusb-1.0-0 \
 && rm -rf /var/lib/apt/lists/*
RUN python3.11 -m venv /opt/capture4d \
 && /opt/capture4d/bin/pip install --no-cache-dir numpy==2.4.6 scipy==1.17.1 opencv-python-headless==5.1.0.95 jsonschema==4.26.0 pyyaml==6.0.4 open3d==0.19.0 torch==2.15.0  pillow==13.0.0 imageio-ffmpeg==0.8.2
ENV PATH=/opt/capture4d/bin:$PATH
