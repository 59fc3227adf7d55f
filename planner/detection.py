"""The smooth detection model the ``detection`` objective minimises (Koopman's exponential detection law).

A target sits in a cell ``c`` of a grid laid over the map with probability ``p_c`` (the map's mass in the
cell). A robot of type ``j`` at ``x`` puts a hazard ``lambda_j K_j(|x - c|)`` on the cell per fine sample,
``K_j(r) = exp(-r^2 / (2 s_j^2))`` windowed at ``3.2 s_j`` (shifted so it falls to zero there); a target in
``c`` survives to sample ``t`` with probability ``exp(-Lambda_c(t))``, ``Lambda_c(t)`` the hazard all
robots put on ``c`` at samples ``0..t``. The model's expected time to first detection, with undetected
targets counted at the horizon, divided by the horizon, is

    J = (1 / M) sum_{t=0}^{M-1} sum_c p_c exp(-Lambda_c(t)),

``M`` the number of steps. The model's value blends in the share still undetected at the horizon,
``S(M) = sum_c p_c exp(-Lambda_c(M))``: ``(1 - beta) J + beta S(M)``, ``beta`` the model's
``horizon_weight`` (:data:`HORIZON_WEIGHT`); ``J`` alone trades mass found by the horizon for earlier finds.
Both are smooth in the positions, and the gradient follows the cell events back to the samples.

Each type's kernel is matched to what :func:`planner.evaluate_plan` counts as a detection
(:class:`SensorKernel.matched`): a straight pass at full speed through the disc of radius ``R`` (``2 sigma``
or ``coverage_radius``), ``p`` per sample inside it, detects a target at offset ``y`` from the path with
probability ``1 - (1 - p)^(2 sqrt(R^2 - y^2) / d)``. The model's pass puts the hazard
``H0 exp(-y^2 / (2 s^2))`` on it; ``H0`` is the evaluator's hazard at the centre, capped at 2.77 (a
probability of 0.94: a sharper kernel saturates and gives no gradient), and ``s`` makes the swept width
``integral of P(y) dy`` the same as the evaluator's. For ``p = 1`` that gives ``s = 0.62 R``.

Sampling: a Gaussian of width ``s`` sampled at spacing ``delta`` sums to its integral within
``2 exp(-2 pi^2 s^2 / delta^2)`` (1e-5 at ``delta = 1.2 s``). So the grid's cells are 1.2 x the narrowest
kernel's ``s`` (coarsened if the widest kernel would cover more than ~250 cells or the grid would exceed
250,000 cells), and along a path only every ``stride``-th sample enters the model, ``stride`` the most
full-speed steps within ``1.2 s`` (its hazard counts ``stride`` times): the model then has no ripple from
the grid or the sampling and costs a fraction of a dense evaluation. The cells holding the last 0.1% of
the mass are dropped (they count as never detected).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

HAZARD_CAP = 2.77
"""Largest hazard one full-speed pass puts on the cell it crosses (detection probability 0.94)."""
HORIZON_WEIGHT = 0.5
"""Weight of the share undetected at the horizon in the model's value (the rest on ``J``, the expected time)."""
WINDOW = 3.2
"""Kernel support in units of its ``s``."""
_EDGE = math.exp(-0.5 * WINDOW * WINDOW)


def _pass_probability_eval(y: Array, radius: float, p: float, step: float) -> Array:
    """The evaluator's detection probability of one straight full-speed pass at offsets ``y``."""
    chord = 2.0 * np.sqrt(np.maximum(radius * radius - y * y, 0.0))
    n = chord / step
    if p >= 1.0:
        return (n > 0).astype(np.float64)
    out: Array = 1.0 - (1.0 - p) ** n
    return out


@dataclass(frozen=True)
class SensorKernel:
    """One robot type's kernel in the detection model.

    Attributes
    ----------
    radius : float
        The evaluator's disc radius (domain units).
    detection_prob : float
        The evaluator's detection probability per sample inside the disc.
    step : float
        Full-speed distance per fine sample (domain units).
    sigma : float
        The kernel's ``s`` (domain units).
    hazard : float
        ``lambda``: the hazard per fine sample at the kernel's centre.
    """

    radius: float
    detection_prob: float
    step: float
    sigma: float
    hazard: float

    @property
    def window(self) -> float:
        """Support radius of the kernel (domain units)."""
        return WINDOW * self.sigma

    @property
    def stride(self) -> int:
        """Fine samples per model sample along a path: full-speed steps within ``1.2 s`` (at least 1)."""
        return max(1, int(math.floor(1.2 * self.sigma / self.step + 1e-9)))

    @property
    def pass_hazard(self) -> float:
        """``H0``: the hazard a straight full-speed pass puts on a cell it crosses."""
        return self.hazard * math.sqrt(2.0 * math.pi) * self.sigma / self.step

    @classmethod
    def matched(cls, radius: float, detection_prob: float, step: float) -> SensorKernel:
        """The kernel whose full-speed pass detects like the evaluator's (see the module docstring)."""
        step = max(step, 1e-12 * radius)
        p = min(detection_prob, 1.0)
        y = np.linspace(-radius, radius, 801)
        dy = y[1] - y[0]
        width_eval = float(np.sum(_pass_probability_eval(y, radius, p, step)) * dy)
        if p >= 1.0:
            h0 = HAZARD_CAP
        else:
            h0 = min(HAZARD_CAP, -(2.0 * radius / step) * math.log1p(-p))
        u = np.linspace(-WINDOW, WINDOW, 641)
        du = u[1] - u[0]
        shape = (np.exp(-0.5 * u * u) - _EDGE) / (1.0 - _EDGE)
        # swept width of the model's pass is s * integral(1 - exp(-H0 shape(u))) du
        unit_width = float(np.sum(1.0 - np.exp(-h0 * shape)) * du)
        sigma = max(width_eval, 1e-12 * radius) / unit_width
        hazard = h0 * step / (math.sqrt(2.0 * math.pi) * sigma)
        return cls(float(radius), float(p), float(step), float(sigma), float(hazard))


def _rebin(n_out: int, n_in: int) -> Array:
    """``(n_out, n_in)`` overlap fractions of equal cells on one axis (each input column sums to 1)."""
    edges_in = np.linspace(0.0, 1.0, n_in + 1)
    edges_out = np.linspace(0.0, 1.0, n_out + 1)
    lo = np.maximum(edges_out[:-1, None], edges_in[None, :-1])
    hi = np.minimum(edges_out[1:, None], edges_in[None, 1:])
    out: Array = np.maximum(hi - lo, 0.0) * n_in
    return out


class DetectionModel:
    """The model's grid, masses and kernels, and its value (``J`` blended with ``S(M)``) with its gradient.

    Parameters
    ----------
    grid : (ny, nx) array
        The information map (rows bottom-up, cell centres), any non-negative scale.
    width, height : float
        Domain extent (domain units).
    kernels : list of SensorKernel
        One per robot type, in team order.
    max_cells : int
        Cap on the number of model cells.
    keep_mass : float
        Share of the mass kept (the lightest cells holding the rest are dropped).
    horizon_weight : float
        ``beta``: weight of the share undetected at the horizon in the value (module docstring), 0..1.
    """

    def __init__(
        self,
        grid: Array,
        width: float,
        height: float,
        kernels: Sequence[SensorKernel],
        *,
        max_cells: int = 250_000,
        keep_mass: float = 0.999,
        horizon_weight: float = HORIZON_WEIGHT,
    ) -> None:
        self.horizon_weight = float(horizon_weight)
        self.width = float(width)
        self.height = float(height)
        self.kernels = list(kernels)
        s_min = min(k.sigma for k in self.kernels)
        s_max = max(k.sigma for k in self.kernels)
        cell = max(1.2 * s_min, WINDOW * s_max * math.sqrt(math.pi / 250.0), math.sqrt(width * height / max_cells))
        self.nx = max(2, math.ceil(width / cell))
        self.ny = max(2, math.ceil(height / cell))
        self.hx = self.width / self.nx
        self.hy = self.height / self.ny
        g = np.asarray(grid, dtype=np.float64)
        mass = _rebin(self.ny, g.shape[0]) @ g @ _rebin(self.nx, g.shape[1]).T
        mass = np.maximum(mass, 0.0)
        mass /= mass.sum()
        flat = mass.ravel()
        order = np.argsort(-flat, kind="stable")
        cum = np.cumsum(flat[order])
        n_keep = int(np.searchsorted(cum, keep_mass * cum[-1]) + 1)
        keep = np.zeros(flat.size, dtype=bool)
        keep[order[:n_keep]] = True
        keep &= flat > 0
        self.mass = flat[keep]
        self.dropped_mass = float(1.0 - self.mass.sum())
        self.n_cells = int(self.mass.size)
        # a border of dummy cells around the grid (index n_cells, mass 0) so that every stencil lookup is
        # valid: no range checks and no masks in the inner loop
        self._stencils = [self._stencil(k) for k in self.kernels]
        self.pad_x = max(int(np.abs(di).max()) for di, _ in self._stencils) + 2
        self.pad_y = max(int(np.abs(dj).max()) for _, dj in self._stencils) + 2
        self.px = self.nx + 2 * self.pad_x
        index = np.full((self.ny + 2 * self.pad_y, self.px), self.n_cells, dtype=np.int64)
        compact = np.full(flat.size, self.n_cells, dtype=np.int64)
        compact[np.flatnonzero(keep)] = np.arange(self.n_cells)
        index[self.pad_y : self.pad_y + self.ny, self.pad_x : self.pad_x + self.nx] = compact.reshape(self.ny, self.nx)
        self.index = index.ravel()
        self._mass_ext = np.r_[self.mass, 0.0]

    def _stencil(self, k: SensorKernel) -> tuple[IntArray, IntArray]:
        """Cell offsets ``(di, dj)`` from the cell nearest a point that can lie within the kernel's window."""
        wx = math.ceil(k.window / self.hx + 0.5)
        wy = math.ceil(k.window / self.hy + 0.5)
        di, dj = np.meshgrid(np.arange(-wx, wx + 1), np.arange(-wy, wy + 1))
        gap_x = np.maximum(np.abs(di) - 0.5, 0) * self.hx
        gap_y = np.maximum(np.abs(dj) - 0.5, 0) * self.hy
        ok = gap_x * gap_x + gap_y * gap_y < k.window * k.window
        return di[ok].astype(np.int64), dj[ok].astype(np.int64)

    def stencil_size(self, kernel: int) -> int:
        """Cells in kernel ``kernel``'s stencil (the window's bounding set of cells around a sample)."""
        return len(self._stencils[kernel][0])

    def kept_share(self, kernel: int) -> float:
        """Share of kernel ``kernel``'s stencil pairs the model keeps (inside the kernel's window), over a
        4 x 4 lattice of positions in one cell near the grid's middle (about the window's area over the
        stencil's: 0.6-0.9 on the benchmark problems; at least 0.05).
        """
        u = (np.arange(4) + 0.5) / 4
        x = (self.nx // 2 + u) * self.hx
        y = (self.ny // 2 + u) * self.hy
        xy = np.stack(np.meshgrid(x, y), axis=-1).reshape(-1, 2)
        sel = self._pairs(xy, kernel, 1.0)[0]
        return max(0.05, sel.size / (len(xy) * self.stencil_size(kernel)))

    # ---- the model ------------------------------------------------------------------------------
    def _pairs(self, xy: Array, kernel: int, scale: float) -> tuple[IntArray, IntArray, Array, Array, Array]:
        """The (sample, cell) pairs within the kernel's window of each sample.

        Returns the flat pair index into the dense ``(P, St)`` stencil layout, the cells, the hazards and the
        dense ``d hazard / dx`` and ``/ dy`` (zero outside the window).
        """
        k = self.kernels[kernel]
        di, dj = self._stencils[kernel]
        ox = np.arange(int(di.min()), int(di.max()) + 1)
        oy = np.arange(int(dj.min()), int(dj.max()) + 1)
        x, y = xy[:, 0], xy[:, 1]
        # the cell whose centre is nearest (clipped to the padded border: far-off samples see nothing)
        ix = np.clip(np.floor(x / self.hx), -1, self.nx).astype(np.int64)
        iy = np.clip(np.floor(y / self.hy), -1, self.ny).astype(np.int64)
        dx = x[:, None] - (ix[:, None] + ox[None, :] + 0.5) * self.hx
        dy = y[:, None] - (iy[:, None] + oy[None, :] + 0.5) * self.hy
        inv2s2 = 0.5 / (k.sigma * k.sigma)
        ex, ey = np.exp(-dx * dx * inv2s2), np.exp(-dy * dy * inv2s2)
        a = di - ox[0]
        b = dj - oy[0]
        e = ex[:, a] * ey[:, b]
        sel = np.flatnonzero(e > _EDGE)
        lam = scale * k.hazard / (1.0 - _EDGE)
        n_st = len(di)
        rows = sel // n_st
        cols = sel - rows * n_st
        base = (iy + self.pad_y) * self.px + (ix + self.pad_x)
        cell = self.index[base[rows] + (dj * self.px + di)[cols]]
        es = e.ravel()[sel]
        h = lam * (es - _EDGE)
        dh = np.zeros(e.shape)
        dh.ravel()[sel] = (-2.0 * inv2s2 * lam) * es
        return sel, cell, h, dh * dx[:, a], dh * dy[:, b]

    def value_and_grad(
        self, samples: Sequence[tuple[int, Array]], steps: int, factor: int = 1
    ) -> tuple[float, list[Array]]:
        """``J`` and its gradient with respect to every sample.

        Parameters
        ----------
        samples : list of (type index, positions)
            Positions ``(n, S, 2)`` of ``n`` robots of that type, ``S`` samples each at the level's times
            (sample ``t`` at time ``t * factor * dt``).
        steps : int
            ``M``: steps at this level (``S - 1``); targets undetected at sample ``M`` count at the horizon.
        factor : int
            Fine samples each sample stands for (its hazard is ``factor`` times a fine sample's).

        Returns
        -------
        value : float
            ``(1 - beta) J + beta S(M)`` in ``[0, 1]``: the model's expected time to first detection over the
            horizon blended with the share undetected at the horizon (module docstring).
        grads : list of (n, S, 2) arrays
            ``dJ / d positions``, one per entry of ``samples``.
        """
        m = max(1, steps)
        blocks = []
        cells, times, hs = [], [], []
        for ti, pos in samples:
            n, s_len, _ = pos.shape
            stride = max(1, self.kernels[ti].stride // max(1, factor))
            kept = np.arange(0, s_len, stride)
            flat = pos[:, kept, :].reshape(-1, 2)
            sel, cell, h, gx, gy = self._pairs(flat, ti, float(factor * stride))
            t_sample = np.tile(kept, n)
            blocks.append((n, s_len, kept, sel, gx, gy))
            cells.append(cell)
            times.append(t_sample[sel // gx.shape[1]])
            hs.append(h)
        cell = np.concatenate(cells)
        t = np.concatenate(times)
        h = np.concatenate(hs)
        if cell.size == 0:
            return 1.0, [np.zeros((n, s_len, 2)) for n, s_len, *_ in blocks]
        order = np.argsort(cell * (m + 1) + t)
        cell, t, h = cell[order], t[order], h[order]
        first = np.empty(cell.size, dtype=bool)
        first[0] = True
        np.not_equal(cell[1:], cell[:-1], out=first[1:])
        group_start = np.flatnonzero(first)
        group_id = np.cumsum(first) - 1
        cs = np.cumsum(h)
        lam = cs - (cs[group_start] - h[group_start])[group_id]  # hazard after each event, within its cell
        t_next = np.empty_like(t)
        t_next[:-1] = t[1:]
        group_end = np.r_[group_start[1:], cell.size] - 1
        t_next[group_end] = m
        pc = self._mass_ext[cell]
        w = pc * (t_next - t) * np.exp(-lam)
        first_mass = pc[group_start]
        value = (float(first_mass @ t[group_start]) + float(w.sum()) + (1.0 - float(first_mass.sum())) * m) / m
        # dJ/dh_e = -(1/M) sum_{e' >= e in the cell} w_e'
        cw = np.cumsum(w)
        beta = self.horizon_weight
        d_sorted = (cw - w - cw[group_end][group_id]) / m
        if beta > 0.0:
            # the share undetected at the horizon: sum_c p_c exp(-Lambda_c(M)); d / dh_e = -p_c exp(-Lambda_c(M))
            end_survival = pc[group_start] * np.exp(-lam[group_end])
            value = (1.0 - beta) * value + beta * (float(end_survival.sum()) + 1.0 - float(first_mass.sum()))
            d_sorted = (1.0 - beta) * d_sorted - beta * end_survival[group_id]
        dh = np.empty_like(h)
        dh[order] = d_sorted
        out = []
        o = 0
        for n, s_len, kept, sel, gx, gy in blocks:
            d = np.zeros(gx.shape)
            d.ravel()[sel] = dh[o : o + sel.size]
            o += sel.size
            g = np.zeros((n, s_len, 2))
            g[:, kept, 0] = np.einsum("ij,ij->i", d, gx).reshape(n, len(kept))
            g[:, kept, 1] = np.einsum("ij,ij->i", d, gy).reshape(n, len(kept))
            out.append(g)
        return value, out

    def value(self, paths: Sequence[tuple[int, Array]]) -> float:
        """The model's value of fine-level paths: ``(type index, (T, 2) positions)`` per robot, one horizon."""
        by_type: dict[int, list[Array]] = {}
        for ti, xy in paths:
            by_type.setdefault(ti, []).append(np.asarray(xy, dtype=np.float64))
        samples = [(ti, np.stack(v)) for ti, v in by_type.items()]
        steps = samples[0][1].shape[1] - 1
        return self.value_and_grad(samples, steps, 1)[0]
