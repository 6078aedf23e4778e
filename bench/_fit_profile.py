"""Where the body fit's time goes: the fit module's phases timed by wrapping them (no code of
the fit changes), per stage."""

from __future__ import annotations

import time
from collections import defaultdict
from contextlib import contextmanager

# (what is wrapped, its name in the table). Inclusive times: normal_equations holds linearise
# and the *_rows terms; the hinge rows are added again by the active-set passes (add_hinges).
PROBLEM_METHODS = (
    ("normal_equations", "normal equations (all)"),
    ("linearise", "  Jacobian build (linearise)"),
    ("_keypoint_rows", "  rows: keypoints3d and reprojection"),
    ("_temporal_rows", "  rows: velocity/acceleration/feet_still"),
    ("_prior_rows", "  rows: pose prior, L2, shape"),
    ("add_hinges", "  rows: hinges (limits, ground)"),
    ("_ground_rows", "    ground rows"),
    ("evaluate", "trial evaluation (loss at a step)"),
)


class FitProfile:
    def __init__(self, fit_module):
        self.module = fit_module
        self.stage = "setup"
        self.seconds: dict[tuple[str, str], float] = defaultdict(float)
        self.calls: dict[tuple[str, str], int] = defaultdict(int)
        self.stages: list[str] = []

    @contextmanager
    def _timed(self, name: str):
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[self.stage, name] += time.perf_counter() - start
            self.calls[self.stage, name] += 1

    def _wrap(self, owner, attribute: str, name: str, sets_stage: bool = False):
        original = getattr(owner, attribute)
        profile = self

        def wrapped(*args, **kwargs):
            if sets_stage:
                stage = next(a for a in args if hasattr(a, "columns"))
                profile.stage = stage.name
                profile.stages.append(stage.name)
            with profile._timed(name):
                return original(*args, **kwargs)

        setattr(owner, attribute, wrapped)

    def install(self) -> FitProfile:
        problem = self.module._SequenceProblem
        for attribute, name in PROBLEM_METHODS:
            self._wrap(problem, attribute, name)
        self._wrap(self.module, "solve", "damped solve (factor + substitution)")
        self._wrap(self.module, "shape_jacobian", "    shape Jacobian")
        self._wrap(self.module, "_levenberg_marquardt", "stage total", sets_stage=True)
        return self

    def rows(self) -> list[tuple]:
        problem = [n for _, n in PROBLEM_METHODS]
        shape = "    shape Jacobian"
        names = ["stage total", "damped solve (factor + substitution)", *problem[:2], shape, *problem[2:]]
        out = []
        for stage in self.stages:
            total = self.seconds[stage, "stage total"]
            for name in names:
                if (stage, name) in self.seconds:
                    seconds = self.seconds[stage, name]
                    out.append((stage, name, self.calls[stage, name], seconds, 100 * seconds / max(total, 1e-9)))
        return out
