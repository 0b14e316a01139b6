"""Tests of the torque -> contact-force map (eq. 7-9)."""

import numpy as np
import pytest

from fallctl.errors import ModelError, NonFiniteInputError, SingularLimbError
from fallctl.maths.polytope.force_map import DEFAULT_MAX_CONDITION, LimbInputError, limb_force_map


def random_limb(rng, n):
    """SPD H (kg m^2), a well-conditioned J (m), bias c (N m), Jdot v (m/s^2)."""
    A = rng.normal(size=(n, n))
    H = A @ A.T + n * np.eye(n)
    J = rng.normal(scale=0.3, size=(3, n))
    c = rng.normal(scale=50.0, size=n)
    Jdot_v = rng.normal(scale=5.0, size=3)
    return H, J, Jdot_v, c


def kkt_force(H, J, Jdot_v, c, tau):
    """Solve [[H, -J^T], [J, 0]] [qddot; F] = [tau - c; -Jdot v] (eq. 7-8 together)."""
    n = len(tau)
    K = np.block([[H, -J.T], [J, np.zeros((3, 3))]])
    x = np.linalg.solve(K, np.concatenate((tau - c, -Jdot_v)))
    return x[:n], x[n:]


@pytest.mark.parametrize("n", [3, 6, 7])
@pytest.mark.parametrize("seed", range(4))
def test_eq9_matches_constrained_dynamics(n, seed):
    rng = np.random.default_rng(seed)
    H, J, Jdot_v, c = random_limb(rng, n)
    fmap = limb_force_map("lf", H, J, Jdot_v, c)
    for tau in [np.zeros(n), *rng.normal(scale=60.0, size=(4, n))]:
        qddot, F = kkt_force(H, J, Jdot_v, c, tau)
        # The KKT solution itself satisfies the contact constraint (eq. 8).
        assert np.allclose(J @ qddot + Jdot_v, 0.0, atol=1e-9)
        F_map = fmap.C_c @ tau + fmap.d_c
        assert np.linalg.norm(F_map - F) <= 1e-9 * np.linalg.norm(F)


def test_lambda_is_the_operational_space_inertia():
    rng = np.random.default_rng(10)
    H, J, Jdot_v, c = random_limb(rng, 7)
    fmap = limb_force_map("rh", H, J, Jdot_v, c)
    M = J @ np.linalg.solve(H, J.T)
    assert np.allclose(fmap.Lambda_c @ M, np.eye(3), atol=1e-10)
    assert np.linalg.eigvalsh(fmap.Lambda_c).min() > 0.0
    # C_c = -Lambda J H^-1 and d_c = Lambda (J H^-1 c - Jdot v), with explicit inverses.
    JHinv = J @ np.linalg.inv(H)
    assert np.allclose(fmap.C_c, -fmap.Lambda_c @ JHinv, rtol=1e-10, atol=1e-12)
    assert np.allclose(fmap.d_c, fmap.Lambda_c @ (JHinv @ c - Jdot_v), rtol=1e-10)
    assert fmap.J_c_condition == pytest.approx(np.linalg.cond(J), rel=1e-12)


def test_drake_shaped_bias_acceleration_is_accepted():
    rng = np.random.default_rng(3)
    H, J, Jdot_v, c = random_limb(rng, 6)
    a = limb_force_map("lf", H, J, Jdot_v, c)
    b = limb_force_map("lf", H, J, Jdot_v.reshape(3, 1), c.reshape(6, 1))
    assert np.array_equal(a.d_c, b.d_c)


def test_singular_jacobian_raises_with_condition_number():
    rng = np.random.default_rng(4)
    H, J, Jdot_v, c = random_limb(rng, 6)
    J[2] = 0.5 * J[0] - 2.0 * J[1]  # rank 2: a stretched limb
    with pytest.raises(SingularLimbError, match="limb 'lh'.*condition number") as info:
        limb_force_map("lh", H, J, Jdot_v, c)
    assert info.value.condition_number > DEFAULT_MAX_CONDITION
    assert info.value.limb == "lh"


def test_condition_threshold():
    rng = np.random.default_rng(5)
    H, J, Jdot_v, c = random_limb(rng, 6)
    U, _, Vt = np.linalg.svd(J, full_matrices=False)
    J = U @ np.diag([1.0, 0.5, 1.0 / 2000.0]) @ Vt  # condition number 2000
    with pytest.raises(SingularLimbError):
        limb_force_map("lf", H, J, Jdot_v, c)
    fmap = limb_force_map("lf", H, J, Jdot_v, c, max_condition=1e4)
    assert fmap.J_c_condition == pytest.approx(2000.0, rel=1e-9)
    tau = rng.normal(scale=50.0, size=6)
    F = kkt_force(H, J, Jdot_v, c, tau)[1]
    assert np.linalg.norm(fmap.C_c @ tau + fmap.d_c - F) <= 1e-8 * np.linalg.norm(F)


def test_bad_inputs_name_the_limb_and_quantity():
    rng = np.random.default_rng(6)
    H, J, Jdot_v, c = random_limb(rng, 6)
    bad_H = H.copy()
    bad_H[1, 2] = np.nan
    with pytest.raises(NonFiniteInputError, match="limb 'rf'.*H_c"):
        limb_force_map("rf", bad_H, J, Jdot_v, c)
    with pytest.raises(NonFiniteInputError, match="limb 'rf'.*c_c"):
        limb_force_map("rf", H, J, Jdot_v, np.r_[c[:-1], np.inf])
    with pytest.raises(LimbInputError, match="limb 'rf'.*J_c.*expected \\(3x6\\)"):
        limb_force_map("rf", H, J[:, :5], Jdot_v, c)
    with pytest.raises(LimbInputError, match="Jdot_v_c"):
        limb_force_map("rf", H, J, Jdot_v[:2], c)
    with pytest.raises(LimbInputError, match="H_c"):
        limb_force_map("rf", H[:, :5], J, Jdot_v, c)
    with pytest.raises(LimbInputError, match="n >= 3"):
        limb_force_map("rf", H[:2, :2], J[:, :2], Jdot_v, c[:2])
    asym = H.copy()
    asym[0, 1] += 1e-3 * np.abs(H).max()
    with pytest.raises(ModelError, match="limb 'rf'.*not symmetric"):
        limb_force_map("rf", asym, J, Jdot_v, c)
    w, V = np.linalg.eigh(H)
    indefinite = V @ np.diag(np.r_[-1.0, w[1:]]) @ V.T
    with pytest.raises(ModelError, match="limb 'rf'.*positive definite.*-1"):
        limb_force_map("rf", indefinite, J, Jdot_v, c)
