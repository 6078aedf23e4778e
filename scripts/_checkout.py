"""Put this checkout's package first on ``sys.path``.

Snakemake adds this folder to the path of every script it runs; importing this
module lets jobs import ``capture4d`` in any environment (uv, conda, container)
without installing it there.
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
