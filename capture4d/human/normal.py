"""Normal equations of a least-squares problem over a sequence, and their damped solution.

Each frame has ``p`` parameters of its own, and a few (the body shape) are shared by all
frames. A residual touches one frame, or a few neighbouring frames (velocity, acceleration,
a foot held still), so the normal matrix is block-banded over frames, with a border for the
shared parameters: ``blocks[d][t]`` is the block of frames t and t + d. It is solved by a
block Cholesky factorisation along the band (linear in frames; torch, so on the fit's
device) and the shared parameters by their Schur complement.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import torch


@dataclass
class NormalEquations:
    """H dx = -g with H = sum of w J^T J and g = sum of w J^T r over all residual rows."""

    blocks: list[torch.Tensor]  # blocks[d]: (T - d, p, p), H[t, t + d]
    grad: torch.Tensor  # (T, p)
    cross: torch.Tensor  # (T, p, s): H[frame t, shared]
    shared: torch.Tensor  # (s, s)
    grad_shared: torch.Tensor  # (s,)

    @classmethod
    def zeros(cls, frames: int, params: int, shared: int, band: int, like: torch.Tensor) -> NormalEquations:
        def new(*shape: int) -> torch.Tensor:
            return torch.zeros(*shape, dtype=like.dtype, device=like.device)

        return cls(
            [new(max(frames - d, 0), params, params) for d in range(band + 1)],
            new(frames, params),
            new(frames, params, shared),
            new(shared, shared),
            new(shared),
        )

    def window(self, start: int, stop: int) -> NormalEquations:
        """The equations of frames start..stop-1 among themselves and with the shared parameters:
        views, so that rows added to it are added to these."""
        return NormalEquations(
            [block[start : max(stop - d, start)] for d, block in enumerate(self.blocks)],
            self.grad[start:stop],
            self.cross[start:stop],
            self.shared,
            self.grad_shared,
        )

    def clone(self) -> NormalEquations:
        return NormalEquations(
            [b.clone() for b in self.blocks],
            self.grad.clone(),
            self.cross.clone(),
            self.shared.clone(),
            self.grad_shared.clone(),
        )

    def add(
        self,
        frames: torch.Tensor,
        jac: torch.Tensor,
        residual: torch.Tensor,
        weight: torch.Tensor,
        jac_shared: torch.Tensor | None = None,
    ) -> None:
        """Rows of residuals: group r (R of them, each m rows) starts at frame ``frames[r]``;
        ``jac`` (A, R, m, p) its derivatives by the parameters of frame ``frames[r] + a``,
        ``residual`` and ``weight`` (R, m), ``jac_shared`` (R, m, s) by the shared parameters."""
        weighted = jac * weight[None, ..., None]
        for a in range(len(jac)):
            at = frames + a
            self.grad.index_add_(0, at, (weighted[a] * residual[..., None]).sum(1))
            for b in range(a, len(jac)):
                self.blocks[b - a].index_add_(0, at, weighted[a].transpose(1, 2) @ jac[b])
            if jac_shared is not None:
                self.cross.index_add_(0, at, weighted[a].transpose(1, 2) @ jac_shared)
        if jac_shared is not None:
            shared_weighted = jac_shared * weight[..., None]
            self.shared += torch.einsum("rms,rmu->su", shared_weighted, jac_shared)
            self.grad_shared += (shared_weighted * residual[..., None]).sum((0, 1))

    def add_points(
        self, jac: torch.Tensor, metric: torch.Tensor, pull: torch.Tensor, jac_shared: torch.Tensor | None = None
    ) -> None:
        """Residual rows that see frame t's points only through their positions, as the quadratic
        form of each point's displacement: sum over rows of w (D dq + r)^2 has ``metric`` M =
        sum w D^T D (T, n, 3, 3) and ``pull`` sum w D^T r (T, n, 3). ``jac`` (T, n, 3, p): the
        points by their frame's parameters, ``jac_shared`` (T, n, 3, s) by the shared ones. A 3D
        keypoint and its pixels in every view fold into one 3 x 3 form, so one product per frame."""
        weighted = (metric @ jac).flatten(1, 2)
        self.blocks[0] += jac.flatten(1, 2).transpose(1, 2) @ weighted
        self.grad += torch.einsum("tncp,tnc->tp", jac, pull)
        if jac_shared is not None:
            self.cross += weighted.transpose(1, 2) @ jac_shared.flatten(1, 2)
            self.shared += torch.einsum("tncs,tncu->su", jac_shared, metric @ jac_shared)
            self.grad_shared += torch.einsum("tncs,tnc->s", jac_shared, pull)

    def add_stencil(
        self,
        jac: torch.Tensor,
        coeffs: tuple[float, ...],
        residual: torch.Tensor,
        weight: torch.Tensor,
        jac_shared: torch.Tensor | None = None,
    ) -> None:
        """Rows of temporal residuals r_s = sum_a coeffs[a] q_{s + a} of per-frame quantities q
        whose derivatives by their own frame's parameters are ``jac`` (T, m, p): ``residual`` and
        ``weight`` (R, m) with R = T - len(coeffs) + 1, ``jac_shared`` (R, m, s) the residuals'
        by the shared parameters. The same as ``add`` with each group's stacked Jacobians, but a
        frame's Jacobian enters every residual it is in, so the weights are summed per frame
        first: one product per block diagonal instead of one per pair of coefficients."""
        frames, rows = len(jac), len(residual)

        def per_frame(values: torch.Tensor, coeff: tuple[float, ...]) -> torch.Tensor:
            # sum over a of coeff[a] values[u - a]: the residual rows frame u is in, by frame
            out = values.new_zeros(frames, *values.shape[1:])
            for a, c in enumerate(coeff):
                out[a : a + rows] += c * values
            return out

        weighted = weight * residual
        self.grad += torch.einsum("tmp,tm->tp", jac, per_frame(weighted, coeffs))
        for d in range(len(coeffs)):
            pairs = tuple(coeffs[a] * coeffs[a + d] for a in range(len(coeffs) - d))
            summed = per_frame(weight, pairs)[: frames - d]
            self.blocks[d] += (jac[: frames - d] * summed[..., None]).transpose(1, 2) @ jac[d:]
        if jac_shared is not None:
            self.cross += jac.transpose(1, 2) @ per_frame(weight[..., None] * jac_shared, coeffs)
            self.shared += torch.einsum("rms,rm,rmu->su", jac_shared, weight, jac_shared)
            self.grad_shared += torch.einsum("rms,rm->s", jac_shared, weighted)


def _damping(matrix: torch.Tensor) -> torch.Tensor:
    """Marquardt's scaling (..., p): the diagonal of ``matrix``, floored well above rounding."""
    diagonal = torch.diagonal(matrix, dim1=-2, dim2=-1).abs()
    if diagonal.numel() == 0:
        return diagonal
    return diagonal.clamp(min=1e-9 * float(diagonal.max()) + 1e-12)


@contextmanager
def _one_thread() -> Iterator[None]:
    """CPU ops on one thread: the factorisation's thousands of small products gain nothing from
    more, and waking the pool's idle (sleeping, ``logs.limit_threads``) workers for each costs more
    than the product."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)


def _factor(blocks: list[torch.Tensor], added: torch.Tensor) -> tuple[list[torch.Tensor], list[list[torch.Tensor]]]:
    """Block Cholesky along the band of H + diag(``added``) (T, p): H = L L^T with lower[t] = L[t, t],
    below[d][t] = L[t + d, t]. The diagonal is added frame by frame (no second copy of the band),
    products fused with their subtraction (``addmm_``) and a frame's off-diagonal blocks solved
    in one triangular solve: the factorisation is thousands of small operations."""
    frames, band, p = len(blocks[0]), len(blocks) - 1, blocks[0].shape[-1]
    lower: list[torch.Tensor] = []
    below: list[list[torch.Tensor]] = [[] for _ in range(band)]
    for t in range(frames):
        pivot = blocks[0][t].clone()
        pivot.diagonal().add_(added[t])
        for d in range(1, min(band, t) + 1):
            pivot.addmm_(below[d - 1][t - d], below[d - 1][t - d].T, alpha=-1)
        factor = torch.linalg.cholesky(pivot)
        lower.append(factor)
        reach = min(band, frames - 1 - t)
        if not reach:
            continue
        rows = torch.cat([blocks[d][t] for d in range(1, reach + 1)], 1)  # H[t, t + d] side by side
        for d in range(1, reach + 1):
            for e in range(1, min(band - d, t) + 1):
                rows[:, (d - 1) * p : d * p].addmm_(below[e - 1][t - e], below[d + e - 1][t - e].T, alpha=-1)
        solved = torch.linalg.solve_triangular(factor, rows, upper=False)
        for d in range(1, reach + 1):
            below[d - 1].append(solved[:, (d - 1) * p : d * p].T)
    return lower, below


def _solve_factored(lower: list[torch.Tensor], below: list[list[torch.Tensor]], rhs: torch.Tensor) -> torch.Tensor:
    """H^-1 rhs (T, p, k) from ``_factor``'s L: forward, then back substitution."""
    frames, band = len(lower), len(below)
    y: list[torch.Tensor] = []
    for t in range(frames):
        b = rhs[t]
        for d in range(1, min(band, t) + 1):
            b = torch.addmm(b, below[d - 1][t - d], y[t - d], alpha=-1)
        y.append(torch.linalg.solve_triangular(lower[t], b, upper=False))
    x: list[torch.Tensor] = [y[0]] * frames
    for t in reversed(range(frames)):
        b = y[t]
        for d in range(1, min(band, frames - 1 - t) + 1):
            b = torch.addmm(b, below[d - 1][t].T, x[t + d], alpha=-1)
        x[t] = torch.linalg.solve_triangular(lower[t].T, b, upper=True)
    return torch.stack(x)


def solve(normal: NormalEquations, damping: float) -> tuple[torch.Tensor, torch.Tensor, float]:
    """The Levenberg-Marquardt step (dx (T, p), d_shared (s,)) of the normal equations damped
    by ``damping`` times Marquardt's scaling, and the reduction of the loss its model predicts."""
    scale, scale_shared = _damping(normal.blocks[0]), _damping(normal.shared)
    with _one_thread():
        lower, below = _factor(normal.blocks, damping * scale)
        both = _solve_factored(lower, below, torch.cat([normal.grad[..., None], normal.cross], -1))
    d_shared = normal.grad_shared
    if len(d_shared):
        # Schur complement of the frames' band: S = C - B^T H^-1 B, S ds = -(g_s - B^T H^-1 g).
        schur = (
            normal.shared
            + torch.diag(damping * scale_shared)
            - torch.einsum("tps,tpu->su", normal.cross, both[..., 1:])
        )
        rhs = normal.grad_shared - torch.einsum("tps,tp->s", normal.cross, both[..., 0])
        d_shared = -torch.linalg.solve(schur, rhs)
    dx = -(both[..., 0] + (both[..., 1:] @ d_shared))
    # The model's loss change is 2 g.d + d.H.d; with (H + damping D) d = -g that is -g.d - damping d.D.d.
    step = (normal.grad * dx).sum() + (normal.grad_shared * d_shared).sum()
    damped = (scale * dx**2).sum() + (scale_shared * d_shared**2).sum()
    return dx, d_shared, float(-step + damping * damped)
