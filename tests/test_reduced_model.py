"""The planner alone (no whole-body controller) from the wall-impact state: the reduced
model of eq. 14-15 driven by its own plans until the 1 cm/s stop (paper section V)."""

import dataclasses

import numpy as np
import pytest
from pydrake.solvers import ClpSolver, MathematicalProgram

from fallctl.maths.planner import (
    GRAVITY_SUPPORT,
    NO_LIMB,
    ReducedModelPlanner,
    nearest_surfaces,
    sideways_speed,
)
from fallctl.model.spec import LIMB_NAMES
from fallctl.model.world import GRAVITY_W as GRAVITY


def run_reduced_model(wall_impact, mode, t_max=2.0):
    robot, snap, surfaces = wall_impact
    planner = ReducedModelPlanner(robot)
    planner.lmpcs.mode = mode
    step0 = planner.new_step(snap, LIMB_NAMES)
    planner.polytopes(snap, LIMB_NAMES, nearest_surfaces(snap, surfaces), 0.7, step0)
    s, sdot = snap.com.copy(), snap.com_velocity.copy()
    T, M = planner.config.lmpc.T, planner.mass
    t, speeds, forces = 0.0, [], []
    while t < t_max:
        speeds.append(np.linalg.norm(sdot))
        if speeds[-1] < planner.config.v_stop:
            return t, np.array(speeds), forces
        # Re-plan from the current reduced state, the polytopes of the impact state held.
        step = planner.new_step(snap, LIMB_NAMES)
        step.polytopes, step.force_maps = step0.polytopes, step0.force_maps
        state = dataclasses.replace(snap, com=s, com_velocity=sdot)
        planner.distribute(state, step)
        planner.brake(state, step)
        assert step.success, step.reason
        F = sum(r.U[0] for r in step.limb_results.values())
        forces.append({c: r.U[0] for c, r in step.limb_results.items()})
        a = F / M + GRAVITY  # eq. 37, held over one MPC step
        s = s + T * sdot + 0.5 * T**2 * a
        sdot = sdot + T * a
        t += T
    return None, np.array(speeds), forces


def test_reduced_model_stops_within_its_polytopes(wall_impact):
    t_stop, speeds, forces = run_reduced_model(wall_impact, "sequential")
    assert t_stop is not None, f"speed stalled at {speeds[-1]:.3f} m/s"
    print(
        f"\nreduced model: from {speeds[0]:.2f} m/s to < 1 cm/s in {t_stop:.3f} s "
        f"({len(speeds) - 1} re-plans)"
    )
    assert t_stop < 1.0
    # The speed decreases (the first plans brake hard, then it settles).
    assert speeds[len(speeds) // 2] < 0.5 * speeds[0]


def test_parallel_and_sequential_paths_agree(wall_impact):
    a = run_reduced_model(wall_impact, "sequential")
    b = run_reduced_model(wall_impact, "threads")
    assert a[0] == pytest.approx(b[0])
    for fa, fb in zip(a[2], b[2], strict=True):
        for c in fa:
            np.testing.assert_allclose(fa[c], fb[c], atol=1e-6)


def test_sideways_speed_is_along_the_walls_horizontal_tangent():
    """|sdot0 . t| with t the wall's horizontal tangent: a velocity along the normal or
    vertical has none, one along the tangent all of it, whatever the wall's tilt and yaw;
    the floor has no sideways direction."""
    for yaw, tilt in [(0.0, 0.0), (0.3, 0.0), (-0.2, 0.35)]:
        n = np.array([-np.cos(tilt) * np.cos(yaw), -np.cos(tilt) * np.sin(yaw), np.sin(tilt)])
        t = np.array([-np.sin(yaw), np.cos(yaw), 0.0])
        assert abs(n @ t) < 1e-12
        assert sideways_speed(2.0 * n, n) == pytest.approx(0.0, abs=1e-12)
        assert sideways_speed([0.0, 0.0, -1.5], n) == pytest.approx(0.0, abs=1e-12)
        assert sideways_speed(0.4 * t + 1.7 * n, n) == pytest.approx(0.4, rel=1e-12)
        assert sideways_speed(-0.4 * t, n) == pytest.approx(0.4, rel=1e-12)
    assert sideways_speed([0.3, 0.2, 0.0], [0.0, 0.0, 1.0]) is None


def _largest_vertical_support(polytopes) -> float:
    """[N] The largest t with (0, 0, t) in the Minkowski sum of the polytopes {f : G f <= h}:
    an LP of its own (Clp) over one force per limb, x = (f_1, ..., f_n, t)."""
    n = len(polytopes)
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(3 * n + 1, "x")
    for i, p in enumerate(polytopes.values()):
        prog.AddLinearConstraint(p.G_c, np.full(len(p.h_c), -np.inf), p.h_c, x[3 * i : 3 * i + 3])
    A = np.hstack([*([np.eye(3)] * n), -np.eye(3)[:, 2:]])  # sum_c f_c - (0, 0, t) = 0
    prog.AddLinearEqualityConstraint(A, np.zeros(3), x)
    prog.AddLinearCost(-x[-1])
    result = ClpSolver().Solve(prog)
    assert result.is_success()
    return float(result.GetSolution(x[-1]))


def test_a_failed_step_names_its_cause(wall_impact):
    """The hands alone cannot carry the robot at the impact: the largest upward force their
    torque-limited polytopes on the wall sum to with no net horizontal force (an LP over
    both) is below M g, so eq. 22 has no solution and the step fails with GRAVITY_SUPPORT;
    the feet alone carry it; no limb is NO_LIMB."""
    robot, snap, surfaces = wall_impact
    planner = ReducedModelPlanner(robot)
    near = nearest_surfaces(snap, surfaces)
    weight = robot.mass * -GRAVITY[2]
    hands = planner.plan(snap, ("lh", "rh"), near, 0.7)
    assert _largest_vertical_support(hands.polytopes) < weight
    assert not hands.success and hands.cause == GRAVITY_SUPPORT and "eq. 22" in hands.reason
    feet = planner.plan(snap, ("lf", "rf"), near, 0.7)
    assert _largest_vertical_support(feet.polytopes) > weight
    assert feet.success and feet.cause == ""
    none = planner.plan(snap, (), near, 0.7)
    assert not none.success and none.cause == NO_LIMB
