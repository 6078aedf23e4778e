# The capture4d-human environment (envs/human.yaml) as a container image, for
# `snakemake --sdm apptainer`. Build: containers/build.sh human (on a local Debian 12 base).
# Versions match uv.lock (tests/test_environments.py keeps them in step).
ARG BASE=localhost/capture4d/base:bookworm
FROM ${BASE}
ARG PIP_CERT
RUN apt-get update \
 && apt-get install -y --no-install-recommends libgl1 libegl1 libgomp1 libusb-1.0-0 \
 && rm -rf /var/lib/apt/lists/*
RUN python3.11 -m venv /opt/capture4d \
 && /opt/capture4d/bin/pip install --no-cache-dir numpy==2.4.6 scipy==1.17.1 opencv-python-headless==5.1.0.95 jsonschema==4.26.0 pyyaml==6.0.4 open3d==0.19.0 torch==2.15.0 matplotlib==3.11.2 imageio-ffmpeg==0.8.2 tqdm==4.70.1 pillow==13.0.0
# mediapipe without its dependencies, as envs/human.post-deploy.sh (its numpy<2 pin is not needed)
RUN /opt/capture4d/bin/pip install --no-cache-dir --no-deps mediapipe==0.10.21 absl-py==2.5.1 attrs==26.1.0 flatbuffers==25.12.19 protobuf==4.25.9
ENV PATH=/opt/capture4d/bin:$PATH
