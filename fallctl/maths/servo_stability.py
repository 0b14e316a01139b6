"""The damping an explicit joint servo can apply without going unstable.

The servo applies tau = K (q_ref - q) - B qdot from the state at the start of each plant
step dt and holds it over the step. The damping alone maps the velocities to
(I - dt H^-1 D) v per step, D = S^T diag(B) S the joint damping in the plant's velocity
space (S selects the joints, the floating base is undamped) and H the mass matrix: the
step is unstable once dt lambda_max(H^-1 D) > 2. The joint-diagonal H_ii overestimates
the inertia a joint sees when the rest of the body moves: on the HRP-4-class model the
large reflected rotor inertias keep dt lambda_max = 0.91 with the stiff PD's gains
(B_i = 2 zeta sqrt(K_i H_ii), half-sitting), but on the Unitree G1 (reflected inertias
0.004-0.025 kg m^2) it is 4.67: measured, its 1 ms stiff PD chattered (the waist yaw torque
alternating sign every step) and fell over within 2 s standing still. Capping each joint at
its own articulated inertia 1 / (H^-1)_ii still left 2.67 (the waist and hip yaws share
the light pelvis), hence the whole-body bound here.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg


def damping_step_gain(B: np.ndarray, H: np.ndarray, v_index: np.ndarray, dt: float) -> float:
    """The step gain dt lambda_max(H^-1 D): the explicit servo's damping step is stable below 2.

    Parameters
    ----------
    B : (n,) ndarray
        Joint damping gains [N m s/rad].
    H : (nv, nv) ndarray
        The mass matrix (floating base included) [kg, kg m, kg m^2].
    v_index : (n,) ndarray of int
        The joints' velocity indices.
    dt : float
        The servo period [s].
    """
    D = np.zeros_like(H)
    D[np.asarray(v_index), np.asarray(v_index)] = B
    return float(dt * scipy.linalg.eigh(D, H, eigvals_only=True)[-1])


def capped_damping(
    B: np.ndarray, H: np.ndarray, v_index: np.ndarray, dt: float, limit: float = 1.0
) -> np.ndarray:
    """``B`` [N m s/rad] scaled down so that dt lambda_max(H^-1 D) <= ``limit``.

    ``limit`` 1 is half the stability bound 2. Gains already within it are returned
    unchanged (the HRP-4-class model's: 0.91); otherwise every joint's damping is scaled
    by the same factor, which keeps their ratios (a per-joint cap does not reach the bound
    where joints share a light body).
    """
    B = np.asarray(B, float)
    gain = damping_step_gain(B, H, v_index, dt)
    return B if gain <= limit else B * (limit / gain)
