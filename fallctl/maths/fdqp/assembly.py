"""The FDQP's result from a solution: eq. 29-30, the degenerate cases, the verification."""

from __future__ import annotations

import numpy as np

from fallctl.maths.fdqp.moments import moment_residuals
from fallctl.maths.fdqp.result import ForceDistribution, verify_distribution

__all__ = ["assemble", "frozen"]


def assemble(inputs, cfg, parts, gains, status, solve_time) -> ForceDistribution:
    """Eq. 29-30 from the forces, the degenerate cases, and the verification of eq. 22-27.

    ``gains`` = (k, k_lp, the moment mode).
    """
    k, k_lp, mode = gains
    limbs, M, sdot0 = inputs.limbs, inputs.M, inputs.sdot0
    reasons = ["low_speed"] if float(np.linalg.norm(sdot0)) < cfg.min_speed else []
    dist = ForceDistribution(limbs=limbs, success=True, status=status, k=k, moments=mode, **parts)
    reason = verify_distribution(dist, inputs, cfg)
    if k < cfg.k_zero:
        # Eq. 30 divides by k: no limb brakes, so the velocity is split evenly and the
        # braking forces set to 0, which keeps sum_c sdot0_c = sdot0 and f_a = -k M sdot0_c.
        k = 0.0
        reasons.append("k_zero")
        parts["f_a"] = {c: np.zeros(3) for c in limbs}
        parts["alpha_a"] = {c: np.zeros_like(a) for c, a in parts["alpha_a"].items()}
        parts["mu_c"] = {c: 0.0 for c in limbs}
    f_g, f_a = parts["f_g"], parts["f_a"]
    if k > 0.0:
        sdot0_c = {c: -f_a[c] / (k * M) for c in limbs}
    else:
        sdot0_c = {c: sdot0 / len(limbs) for c in limbs}
    res_g = res_a = np.full(3, np.nan)
    if inputs.moments is not None:
        res_g, res_a = moment_residuals(inputs.moments, limbs, f_g, f_a, k)
    return ForceDistribution(
        limbs=limbs,
        success=not reason,
        status=status if not reason else "verification_failed",
        reason=f"FDQP ({cfg.solver}, {inputs.form}) solution fails: {reason}" if reason else "",
        form=inputs.form,
        k=k,
        k_lp=k_lp,
        g_c={c: frozen(-f_g[c] / M) for c in limbs},
        sdot0_c={c: frozen(s) for c, s in sdot0_c.items()},
        f_g={c: frozen(f) for c, f in f_g.items()},
        f_a={c: frozen(f) for c, f in f_a.items()},
        lambda_c=parts["lambda_c"],
        mu_c=parts["mu_c"],
        alpha_g={c: frozen(a) for c, a in parts["alpha_g"].items()},
        alpha_a={c: frozen(a) for c, a in parts["alpha_a"].items()},
        degenerate=bool(reasons),
        degenerate_reason="+".join(reasons),
        k_capped=k >= cfg.k_max * (1.0 - 1e-6),
        solver=cfg.solver,
        solve_time=solve_time,
        moments=mode,
        moment_residual_g=frozen(res_g),
        moment_residual_a=frozen(res_a),
    )


def frozen(a):
    """A read-only float copy of ``a``."""
    a = np.array(a, float)
    a.flags.writeable = False
    return a
