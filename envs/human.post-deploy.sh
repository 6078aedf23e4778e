#!/usr/bin/env bash
# Run by `snakemake --sdm conda` once envs/human.yaml is created. mediapipe 0.10.21 (BlazePose, the
# keypoints_2d default) is the last wheel that carries its models; its metadata asks for numpy<2, jax
# and audio packages that the pose solution never imports, and it runs on numpy 2.4 (pyproject.toml
# overrides the same requirements for uv). So it goes in without its dependencies, with the ones it
# imports. Versions match uv.lock (tests/test_environments.py keeps them in step).
set -euo pipefail
pip install --no-deps mediapipe==0.10.21 absl-py==2.5.1 attrs==26.1.0 flatbuffers==25.12.19 protobuf==4.25.9
