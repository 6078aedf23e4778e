"""The captions of a sequence's QC figures: what each shows and what good looks like.

The report's caption files (``report/qc_<name>.rst``) are the one text: Snakemake renders them
into the report with the rule's params, and the overview page renders them here with the same
QC settings, so that a changed threshold changes both.
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from types import SimpleNamespace

import jinja2

from ..settings import Qc

REPORT_DIR = Path(__file__).resolve().parents[2] / "report"


def figure_caption(name: str, settings: Qc) -> str:
    """The caption of QC figure ``name`` (report/qc_<name>.rst) with the thresholds of ``settings``."""
    template = jinja2.Template((REPORT_DIR / f"qc_{name}.rst").read_text())
    return template.render(snakemake=SimpleNamespace(params=SimpleNamespace(settings=asdict(settings)))).strip()
