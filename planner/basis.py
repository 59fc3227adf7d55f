"""The Mathew-Mezic ergodic metric on the rectangle ``[0, W] x [0, H]``.

Basis functions ``f_k(x) = cos(k1 pi x / W) cos(k2 pi y / H) / h_k`` for integer ``k1, k2 = 0..K-1``,
with ``h_k`` their L2 norm over the domain, weights ``Lambda_k = (1 + |k|^2)^-1.5`` (``k`` the integer index
vector, d = 2). Cosine and sine tables for all ``k`` come from one ``cos``/``sin`` per coordinate by the
angle-addition (Chebyshev) recurrence, so trajectory coefficients are one matrix product ``Cx^T Cy`` and
their gradient two more.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def cos_sin_tables(theta: Array, n: int) -> tuple[Array, Array]:
    """Return ``cos(k theta)`` and ``sin(k theta)`` for ``k = 0..n-1``, each of shape ``(n, len(theta))``.

    One complex exponential per point, then the angle-addition recurrence
    ``e^{i(k+1)t} = e^{ikt} e^{it}`` (contiguous rows, ``k`` first): no further trigonometric calls.
    """
    theta = np.asarray(theta, dtype=np.float64)
    z = np.exp(1j * theta)
    table = np.empty((n, theta.shape[0]), dtype=np.complex128)
    table[0] = 1.0
    for k in range(1, n):
        np.multiply(table[k - 1], z, out=table[k])
    return table.real, table.imag


@dataclass(frozen=True)
class Basis:
    """The cosine basis of a ``width x height`` rectangle with ``K`` indices per axis.

    Attributes
    ----------
    width, height : float
        Domain extent (domain units).
    K : int
        Indices ``0..K-1`` per axis.
    h : (K, K) array
        Normalisers ``h_k`` (L2 norm of the unnormalised cosine product over the domain).
    lam : (K, K) array
        Weights ``Lambda_k = (1 + k1^2 + k2^2)^-1.5``.
    omega_sq : (K, K) array
        ``|omega_k|^2 = (k1 pi / W)^2 + (k2 pi / H)^2`` in 1 / domain unit^2 (for sensor footprints).
    """

    width: float
    height: float
    K: int
    h: Array
    lam: Array
    omega_sq: Array

    @classmethod
    def make(cls, width: float, height: float, K: int) -> Basis:
        """Build the basis tables for the rectangle ``[0, width] x [0, height]``."""
        k = np.arange(K, dtype=np.float64)
        half = np.where(k == 0, 1.0, 0.5)
        h = np.sqrt(np.outer(half, half) * width * height)
        lam = (1.0 + k[:, None] ** 2 + k[None, :] ** 2) ** -1.5
        omega_sq = (k[:, None] * np.pi / width) ** 2 + (k[None, :] * np.pi / height) ** 2
        return cls(float(width), float(height), int(K), h, lam, omega_sq)

    def tables(self, xy: Array) -> tuple[Array, Array, Array, Array]:
        """Return ``Cx, Sx, Cy, Sy`` (each ``(K, P)``) for positions ``xy`` of shape ``(P, 2)``."""
        cx, sx = cos_sin_tables(xy[:, 0] * (np.pi / self.width), self.K)
        cy, sy = cos_sin_tables(xy[:, 1] * (np.pi / self.height), self.K)
        return cx, sx, cy, sy

    def coefficients(self, xy: Array, weights: Array | None = None) -> Array:
        """Return ``sum_p w_p f_k(x_p)`` as a ``(K, K)`` array (unit weights when ``weights`` is None)."""
        cx, _, cy, _ = self.tables(np.asarray(xy, dtype=np.float64))
        if weights is not None:
            cx = cx * np.asarray(weights, dtype=np.float64)[None, :]
        out: Array = (cx @ cy.T) / self.h
        return out

    def map_coefficients(self, grid: Array) -> Array:
        """Return ``phi_k`` of a grid map (rows bottom-up, cell centres), normalised to sum 1.

        The grid is separable in the cosine basis, so this costs two matrix products.
        """
        grid = np.asarray(grid, dtype=np.float64)
        total = grid.sum()
        if not np.isfinite(total) or total <= 0:
            raise ValueError("information map must be finite with a positive sum")
        p = grid / total
        ny, nx = p.shape
        xs = (np.arange(nx) + 0.5) * (self.width / nx)
        ys = (np.arange(ny) + 0.5) * (self.height / ny)
        cx, _ = cos_sin_tables(xs * (np.pi / self.width), self.K)
        cy, _ = cos_sin_tables(ys * (np.pi / self.height), self.K)
        out: Array = (cx @ p.T @ cy.T) / self.h
        return out

    def footprint_filter(self, sigma: float | None, detection_prob: float = 1.0) -> Array:
        """Return ``p exp(-sigma^2 |omega_k|^2 / 2)`` (all ones for a point sensor, ``sigma=None``)."""
        if sigma is None:
            return np.full((self.K, self.K), float(detection_prob))
        f: Array = detection_prob * np.exp(-0.5 * sigma * sigma * self.omega_sq)
        return f

    def metric(self, c: Array, phi: Array) -> float:
        """Return ``E = sum_k Lambda_k (c_k - phi_k)^2``."""
        d = c - phi
        return float(np.sum(self.lam * d * d))


def ergodic_metric(basis: Basis, phi: Array, positions: list[Array] | Array) -> float:
    """The reference metric of a set of trajectories: ``c_k = 1/(N T) sum_i sum_t f_k(x_i(t))``.

    ``positions`` is an ``(N, T, 2)`` array or a list of ``(T_i, 2)`` arrays (domain units).
    """
    pts = np.concatenate([np.asarray(p, dtype=np.float64).reshape(-1, 2) for p in positions])
    c = basis.coefficients(pts) / pts.shape[0]
    return basis.metric(c, phi)


def footprint_metric(
    basis: Basis, phi: Array, positions: list[Array], filters: list[Array], detection_probs: list[float]
) -> float:
    """The team metric with sensor footprints.

    Each robot ``i`` contributes its time-averaged coefficients ``s_i`` filtered by ``F_i`` (its
    ``footprint_filter``), weighted by its share of the team's detection probability:
    ``c_k = sum_i F_i(k) s_i(k) / sum_i p_i``. For a point-sensor team this is the reference metric; the
    normalisation by ``sum_i p_i`` makes ``c_0 = phi_0`` reachable whatever the detection probabilities.
    """
    total_p = float(sum(detection_probs))
    c = np.zeros((basis.K, basis.K))
    for pos, filt in zip(positions, filters, strict=True):
        pos = np.asarray(pos, dtype=np.float64)
        c += filt * basis.coefficients(pos) / pos.shape[0]
    return basis.metric(c / total_p, phi)
