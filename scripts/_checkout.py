"""Put this checkout's package first on ``sys.path``, and size the native thread pools.

Snakemake adds this folder to the path of every script it runs; importing this
module first lets jobs import ``capture4d`` in any environment (uv, conda, container)
without installing it there. It also sizes OpenMP, BLAS and PyTorch to the rule's
``threads``, with idle workers sleeping rather than spinning: imported before numpy and
torch, it runs before they read those settings. ``settings`` gives the rule's settings.
"""

import sys
from pathlib import Path

import __main__

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from capture4d.logs import limit_threads  # noqa: E402  (after the path is set)

if hasattr(__main__, "snakemake"):  # Snakemake's script preamble defines it
    limit_threads(__main__.snakemake.threads)


def settings(cls):
    """The rule's settings, the dataclass ``cls`` of capture4d.settings, from its ``settings`` param."""
    from capture4d.settings import from_params  # after limit_threads: it loads numpy

    return from_params(cls, __main__.snakemake.params.settings)
