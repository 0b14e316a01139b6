"""Costs and constraints of the limb MPC, condensed onto the forces U (eq. 32-36, 13).

Copra's ``costFunctions.h`` and ``constraints.h``: each term is expressed on the stacked
forces ``U = [u^0; ...; u^{N-1}]`` through the preview system ``X = Phi x^0 + Psi U + zeta_c``
(:mod:`fallctl.preview`), as ``U^T Q U + 2 l^T U`` or as ``A U <= b``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from fallctl.maths.lmpc.preview import PreviewSystem

__all__ = [
    "STATE_COSTS",
    "BlockPattern",
    "control_constraint",
    "control_cost",
    "pad_rows",
    "row_count",
    "target_cost",
    "trajectory_cost",
]


def _condense_state_cost(ps: PreviewSystem, rows: slice, x0, g_c, x_target, w_x):
    w = np.tile(np.asarray(w_x, dtype=float), (rows.stop - rows.start) // 6)
    Psi = ps.Psi[rows]
    WPsi = w[:, None] * Psi
    X_t = np.tile(np.asarray(x_target, dtype=float), (rows.stop - rows.start) // 6)
    r = ps.Phi[rows] @ x0 + ps.zeta(g_c)[rows] - X_t
    return Psi.T @ WPsi, WPsi.T @ r


def target_cost(ps: PreviewSystem, x0, g_c, x_target, w_x) -> tuple[np.ndarray, np.ndarray]:
    """Condense the terminal cost ``(x^N - x_t)^T W_x (x^N - x_t)`` onto U (eq. 36 as printed).

    With ``x^N = Phi_N x0 + Psi_N U + zeta_N`` (last block of eq. 32) the cost equals
    ``U^T Q U + 2 l^T U + const``, ``Q = Psi_N^T W_x Psi_N``,
    ``l = Psi_N^T W_x (Phi_N x0 + zeta_N - x_t)``.

    Parameters
    ----------
    ps : PreviewSystem
        Dynamics (eq. 31-35).
    x0 : numpy.ndarray
        (6,) initial state [m, m/s].
    g_c : numpy.ndarray
        (3,) gravity share [m/s^2].
    x_target : numpy.ndarray
        (6,) target x_t [m, m/s] (paper: [s^0; 0]).
    w_x : numpy.ndarray
        (6,) diagonal of W_x [1/m^2, 1/(m/s)^2].

    Returns
    -------
    tuple of numpy.ndarray
        Q (3N, 3N) [1/N^2] and l (3N,) [1/N].
    """
    return _condense_state_cost(ps, slice(6 * ps.N - 6, 6 * ps.N), x0, g_c, x_target, w_x)


def trajectory_cost(ps: PreviewSystem, x0, g_c, x_target, w_x) -> tuple[np.ndarray, np.ndarray]:
    """Condense ``sum_{k=1}^{N} (x^k - x_t)^T W_x (x^k - x_t)`` onto U (eq. 36 read on X).

    Eq. 36 writes x_c^N, but eq. 32-33 name the stacked prediction X_c^N; this reads it as
    the whole of X = [x^1; ...; x^N] (Copra's TrajectoryCost): ``Q = Psi^T W Psi``,
    ``l = Psi^T W (Phi x0 + zeta_c - tile(x_t))``, ``W = blockdiag(W_x)``. Same parameters
    and returns as :func:`target_cost`.
    """
    return _condense_state_cost(ps, slice(0, 6 * ps.N), x0, g_c, x_target, w_x)


STATE_COSTS = {"terminal": target_cost, "trajectory": trajectory_cost}


def control_cost(N: int, w_u: float, u_ref) -> tuple[np.ndarray, np.ndarray]:
    """Condense ``w_u sum_k |u^k - u_ref|^2`` to ``U^T Q U + 2 l^T U + const`` (eq. 36).

    ``u_ref = -M g_c`` [N] (the limb's gravity share, eq. 29): penalising u itself made the
    feet sag. ``Q = w_u I``, ``l = -w_u tile(u_ref)``.

    Parameters
    ----------
    N : int
        Horizon [steps].
    w_u : float
        Effort weight [1/N^2].
    u_ref : numpy.ndarray
        (3,) reference force [N].
    """
    return w_u * np.eye(3 * N), -w_u * np.tile(np.asarray(u_ref, dtype=float), N)


def control_constraint(N: int, G_c, h_c) -> tuple[sp.csc_matrix, np.ndarray]:
    """Stack the polytope ``G_c u^k <= h_c`` for k = 0..N-1 (eq. 13 on each step).

    Returns ``(blockdiag(G_c, ..., G_c), tile(h_c))``: a (mN, 3N) sparse matrix [1] and
    (mN,) [N]. Reference builder; :class:`LimbMpc` fills the same matrix in place.
    """
    G_c, h_c = np.asarray(G_c, dtype=float), np.asarray(h_c, dtype=float)
    return sp.kron(sp.eye(N), G_c, format="csc"), np.tile(h_c, N)


class BlockPattern:
    """CSC matrix ``blockdiag_b(I_N kron G_b)`` whose values are rewritten in place.

    ``rows[b]`` is the row count of block b's G_b. The sparsity pattern is fixed, so an
    update is one strided copy instead of a ``kron`` (60-230 us measured).
    """

    def __init__(self, N: int, rows: tuple[int, ...]):
        self.N, self.rows = N, tuple(int(m) for m in rows)
        steps = np.arange(3 * N) // 3  # step k of each column 3k + i of a block
        indices, row0 = [], 0
        for m in self.rows:
            indices.append(((row0 + steps * m)[:, None] + np.arange(m)).ravel())
            row0 += N * m
        indptr = np.r_[0, np.cumsum(np.repeat(self.rows, 3 * N))]
        indices = np.concatenate(indices)
        shape = (row0, 3 * N * len(self.rows))
        self.A = sp.csc_matrix((np.zeros(indices.size), indices, indptr), shape=shape)
        self._segments = np.r_[0, np.cumsum(np.asarray(self.rows) * 3 * N)]

    def fill(self, Gs) -> sp.csc_matrix:
        """Write the (rows[b], 3) matrices Gs[b] into the pattern and return it."""
        for b, G in enumerate(Gs):
            seg = self.A.data[self._segments[b] : self._segments[b + 1]]
            seg.reshape(self.N, -1)[:] = G.T.ravel()
        return self.A


def pad_rows(G_c, h_c, cap: int) -> tuple[np.ndarray, np.ndarray]:
    """Pad ``G_c u <= h_c`` to ``cap`` rows with ``0 u <= 1``; ``cap = 0`` keeps them."""
    m = G_c.shape[0]
    if cap == 0 or m == cap:
        return G_c, h_c
    G_pad, h_pad = np.zeros((cap, 3)), np.ones(cap)
    G_pad[:m], h_pad[:m] = G_c, h_c
    return G_pad, h_pad


def row_count(m: int, capacity: int) -> int:
    """Rows per step allocated for m polytope rows: m, or the capacity, doubled if needed."""
    while capacity and m > capacity:
        capacity *= 2
    return capacity or m
