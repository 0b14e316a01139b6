"""Preview system of a limb's virtual CoM: the condensed double integrator (eq. 31-35).

Each contacting limb c drives a virtual CoM (s_c, sdot_c) obeying eq. 15,
``F_c = M (sddot_c - g_c)``, i.e. ``sddot_c = u_c / M + g_c`` with ``u_c = F_c`` [N] the
contact force on the robot (world frame) and g_c [m/s^2] the limb's share of gravity.
This module holds only the dynamics and their stacked prediction, as Copra's
``PreviewSystem`` does; costs and constraints live in :mod:`fallctl.lmpc`.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from fallctl.errors import PreviewShapeError, ScenarioError

__all__ = ["PreviewShapeError", "PreviewSystem", "get_preview_system"]


def _check_shape(name: str, value: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    value = np.asarray(value, dtype=float)
    if value.shape != shape:
        raise PreviewShapeError(f"{name}: expected shape {shape}, got {value.shape}")
    return value


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


class PreviewSystem:
    r"""Discretised virtual-CoM double integrator and its stacked prediction (eq. 31-35).

    Zero-order hold on the force over each step of length T gives eq. 31,

    .. math::
        x^{k+1} = A x^k + B u^k + E_c, \quad
        A = \begin{bmatrix} I & T I \\ 0 & I \end{bmatrix}, \quad
        B = \begin{bmatrix} \tfrac{T^2}{2M} I \\ \tfrac{T}{M} I \end{bmatrix}, \quad
        E_c = \begin{bmatrix} \tfrac{T^2}{2} g_c \\ T g_c \end{bmatrix},

    with x = [s; sdot] [m, m/s]. **Eq. 31 as printed lacks the 1/M on the force input**;
    it is restored here since u is a force [N] (continuous model above eq. 31).

    Stacking N steps gives eq. 32, ``X = Phi x^0 + Psi U + zeta_c``, with
    ``U = [u^0; ...; u^{N-1}]`` (eq. 34). Eq. 33 puts x^0 into X but eq. 35's
    ``Phi = [A; A^2; ...; A^N]`` does not; we follow eq. 35: **X = [x^1; ...; x^N]**
    (6N,), so block k (0-based) of X is x^{k+1}. Then
    ``Psi[k, j] = A^{k-j} B`` (j <= k) and ``zeta_c = Theta E_c`` with
    ``Theta[k] = sum_{i=0}^{k} A^i`` (eq. 35); ``zeta_c = Z g_c`` with the fixed (6N, 3)
    matrix ``Z = Theta [T^2/2 I; T I]``, one matvec per new g_c.

    Parameters
    ----------
    T : float
        Sampling period [s] (paper: 0.015).
    N : int
        Number of steps of the horizon (paper: 15).
    M : float
        Total robot mass [kg].

    Attributes
    ----------
    A, B : numpy.ndarray
        (6, 6) and (6, 3) one-step matrices of eq. 31 (B with 1/M).
    Phi, Psi : numpy.ndarray
        (6N, 6) and (6N, 3N) stacked matrices of eq. 35.
    Theta : numpy.ndarray
        (6N, 6) map from E_c to zeta_c (eq. 35).
    Z : numpy.ndarray
        (6N, 3) map from g_c [m/s^2] to zeta_c.
    """

    def __init__(self, T: float = 0.015, N: int = 15, M: float = 1.0):
        if not (np.isfinite(T) and T > 0.0):
            raise ScenarioError(f"preview system: sampling period T = {T!r} s must be > 0")
        if int(N) != N or N < 1:
            raise ScenarioError(f"preview system: horizon N = {N!r} must be an integer >= 1")
        if not (np.isfinite(M) and M > 0.0):
            raise ScenarioError(f"preview system: mass M = {M!r} kg must be > 0")
        self.T, self.N, self.M = float(T), int(N), float(M)
        I3 = np.eye(3)
        A = np.block([[I3, T * I3], [np.zeros((3, 3)), I3]])
        B_g = np.vstack([0.5 * T**2 * I3, T * I3])  # E_c = B_g g_c
        B = B_g / M
        powers = [np.eye(6)]
        for _ in range(self.N):
            powers.append(A @ powers[-1])
        n = self.N
        Phi = np.vstack(powers[1:])
        Psi = np.zeros((6 * n, 3 * n))
        Theta = np.zeros((6 * n, 6))
        acc = np.zeros((6, 6))
        for k in range(n):
            acc = acc + powers[k]
            Theta[6 * k : 6 * k + 6] = acc
            for j in range(k + 1):
                Psi[6 * k : 6 * k + 6, 3 * j : 3 * j + 3] = powers[k - j] @ B
        self.A, self.B, self.B_g = _readonly(A), _readonly(B), _readonly(B_g)
        self.Phi, self.Psi, self.Theta = _readonly(Phi), _readonly(Psi), _readonly(Theta)
        self.Z = _readonly(Theta @ B_g)

    def E(self, g_c: np.ndarray) -> np.ndarray:
        """Return the one-step gravity term ``E_c = [T^2/2 g_c; T g_c]`` (eq. 31), (6,)."""
        return self.B_g @ _check_shape("g_c", g_c, (3,))

    def zeta(self, g_c: np.ndarray) -> np.ndarray:
        """Return the stacked gravity drift ``zeta_c = Theta E_c`` (eq. 35), (6N,) [m, m/s].

        Parameters
        ----------
        g_c : numpy.ndarray
            (3,) limb's gravity share [m/s^2].
        """
        return self.Z @ _check_shape("g_c", g_c, (3,))

    def predict(self, x0: np.ndarray, U: np.ndarray, g_c: np.ndarray) -> np.ndarray:
        """Return the predicted states ``X = Phi x^0 + Psi U + zeta_c`` (eq. 32) as (N, 6).

        Parameters
        ----------
        x0 : numpy.ndarray
            (6,) initial state [s^0; sdot^0_c] [m, m/s].
        U : numpy.ndarray
            (N, 3) or (3N,) forces u^0 .. u^{N-1} [N].
        g_c : numpy.ndarray
            (3,) gravity share [m/s^2].

        Returns
        -------
        numpy.ndarray
            (N, 6) rows x^1 .. x^N.
        """
        x0 = _check_shape("x0", x0, (6,))
        U = np.asarray(U, dtype=float).reshape(-1)
        _check_shape("U", U, (3 * self.N,))
        X = self.Phi @ x0 + self.Psi @ U + self.zeta(g_c)
        return X.reshape(self.N, 6)


@lru_cache(maxsize=32)
def get_preview_system(T: float, N: int, M: float) -> PreviewSystem:
    """Return the shared :class:`PreviewSystem` for (T [s], N, M [kg]), built once (eq. 35).

    Parameters
    ----------
    T : float
        Sampling period [s].
    N : int
        Horizon length (steps).
    M : float
        Total mass [kg].
    """
    return PreviewSystem(float(T), int(N), float(M))
