"""DAQP on programs held in a MathematicalProgram, against Clarabel and by hand."""

import dataclasses

import numpy as np
import pytest
from pydrake.solvers import ClarabelSolver, MathematicalProgram

from fallctl.maths.dense_qp import (
    DaqpWithFallback,
    LeastDistanceForm,
    daqp_solve,
    program_matrices,
)


def random_program(seed, n=12, m=8, n_eq=2):
    """A strictly convex QP with two-sided rows, equalities and variable boxes."""
    rng = np.random.default_rng(seed)
    L = rng.normal(size=(n, n))
    Q = L @ L.T + 0.1 * np.eye(n)
    b = rng.normal(size=n)
    A = rng.normal(size=(m, n))
    E = rng.normal(size=(n_eq, n))
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(n, "x")
    prog.AddQuadraticCost(Q, b, x, is_convex=True)
    prog.AddLinearConstraint(A, -np.ones(m), np.ones(m), x)
    prog.AddLinearEqualityConstraint(E, 0.1 * np.ones(n_eq), x)
    prog.AddBoundingBoxConstraint(-0.5, 0.5, x)
    return prog, x, (Q, b, A, E)


def test_program_matrices_read_back_what_was_built():
    prog, _, (Q, b, A, E) = random_program(0)
    m = program_matrices(prog)
    np.testing.assert_allclose(m.Q, Q, rtol=1e-12)
    np.testing.assert_allclose(m.b, b, rtol=1e-12)
    np.testing.assert_allclose(m.A, np.vstack([A, E]), rtol=1e-12)
    np.testing.assert_allclose(m.lower, np.r_[-np.ones(len(A)), 0.1 * np.ones(len(E))])
    np.testing.assert_allclose(m.upper, np.r_[np.ones(len(A)), 0.1 * np.ones(len(E))])
    assert np.all(m.x_lower == -0.5) and np.all(m.x_upper == 0.5)


@pytest.mark.parametrize("seed", range(5))
def test_daqp_finds_clarabels_optimum_and_meets_every_row(seed):
    prog, x, (Q, b, A, E) = random_program(seed)
    r = daqp_solve(prog)
    assert r.success, r.status
    ref = ClarabelSolver().Solve(prog)
    assert ref.is_success()
    np.testing.assert_allclose(r.x, ref.GetSolution(x), atol=1e-6)
    assert np.all(np.abs(A @ r.x) <= 1 + 1e-9)
    np.testing.assert_allclose(E @ r.x, 0.1, atol=1e-9)
    assert np.all(np.abs(r.x) <= 0.5 + 1e-9)


def test_unconstrained_optimum_by_hand():
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(2)
    Q = np.array([[2.0, 0.5], [0.5, 1.0]])
    prog.AddQuadraticCost(Q, np.array([1.0, -1.0]), x, is_convex=True)
    r = daqp_solve(prog)
    np.testing.assert_allclose(r.x, np.linalg.solve(Q, [-1.0, 1.0]), atol=1e-12)


def test_warm_start_gives_the_same_optimum():
    prog, _, _ = random_program(3)
    cold = daqp_solve(prog)
    warm = daqp_solve(prog, cold.x + 1e-3)
    assert warm.success
    np.testing.assert_allclose(warm.x, cold.x, atol=1e-9)


def test_infeasible_program_is_a_failed_result_with_a_finite_point():
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(2)
    prog.AddQuadraticCost(np.eye(2), np.zeros(2), x, is_convex=True)
    prog.AddLinearConstraint(np.array([[1.0, 1.0]]), [2.0], [np.inf], x)
    prog.AddBoundingBoxConstraint(-0.5, 0.5, x)
    start = np.array([0.1, 0.2])
    r = daqp_solve(prog, start)
    assert not r.success and "Infeasible" in r.status
    np.testing.assert_array_equal(r.x, start)


def test_a_nonlinear_cost_is_refused_by_name():
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(1)
    prog.AddCost(x[0] ** 4)
    with pytest.raises(ValueError, match="linear/quadratic"):
        program_matrices(prog)


def test_a_solve_daqp_cannot_finish_is_redone_by_the_fallback_and_counted():
    prog, x, _ = random_program(4)
    ref = ClarabelSolver().Solve(prog)
    # One DAQP iteration cannot reach the optimum of 12 variables and 18 rows.
    solver = DaqpWithFallback(prog, ClarabelSolver(), iter_limit=1)
    r = solver.solve()
    assert r.success and solver.n_fallbacks == 1 and solver.n_solves == 1
    assert "IterationLimit" in r.status
    np.testing.assert_allclose(r.x, ref.GetSolution(x), atol=1e-6)
    exact = DaqpWithFallback(prog, ClarabelSolver())
    assert exact.solve().success and exact.n_fallbacks == 0
    # Without a fallback the missed solve is returned failed (the caller holds its last
    # answer), counted all the same.
    alone = DaqpWithFallback(prog, None, iter_limit=1)
    r = alone.solve()
    assert not r.success and "IterationLimit" in r.status and alone.n_fallbacks == 1


def test_the_fallback_reads_the_program_its_owner_writes_only_then():
    """An owner that hands DAQP matrices and writes its program on demand: ``write`` runs
    before a fallback solve (and only then), so the fallback solves this solve's QP."""
    prog, x, (Q, b, A, E) = random_program(4)
    m = program_matrices(prog)
    moved = dataclasses.replace(m, b=m.b + 1.0)  # this solve's QP; prog still holds m
    cost = prog.quadratic_costs()[0].evaluator()
    writes = []

    def write():
        writes.append(1)
        cost.UpdateCoefficients(Q, b + 1.0)

    exact = daqp_solve(moved)
    solver = DaqpWithFallback(prog, ClarabelSolver(), write=write)
    assert solver.solve(None, moved).success and not writes  # DAQP alone: nothing written
    missing = DaqpWithFallback(prog, ClarabelSolver(), write=write, iter_limit=1)
    r = missing.solve(None, moved)
    assert r.success and missing.n_fallbacks == 1 and writes == [1]
    np.testing.assert_allclose(r.x, exact.x, atol=1e-6)


@pytest.mark.parametrize("seed", range(5))
def test_a_working_set_warm_start_reaches_the_cold_optimum_in_fewer_iterations(seed):
    """A sequence of perturbed programs (a tick's coefficients moving): started from the
    last optimum's working set, DAQP reaches the optimum of a cold solve, with no more
    iterations in total; a working set of the wrong size is ignored."""
    prog, x, (Q, b, A, E) = random_program(seed, n=20, m=30, n_eq=2)
    cost = prog.quadratic_costs()[0].evaluator()
    rng = np.random.default_rng(seed)
    working, warm_iterations, cold_iterations = None, 0, 0
    for _ in range(10):
        b = b + 0.05 * rng.normal(size=len(b))
        cost.UpdateCoefficients(Q, b)
        m = program_matrices(prog)
        cold = daqp_solve(m)
        warm = daqp_solve(m, None, working)
        assert cold.success and warm.success
        np.testing.assert_allclose(warm.x, cold.x, atol=1e-8)
        assert np.all(np.isin(warm.working_set, [0, 1, 3]))  # active, at the lower bound
        working = warm.working_set
        warm_iterations += warm.iterations
        cold_iterations += cold.iterations
    assert warm_iterations <= cold_iterations
    wrong_size = daqp_solve(m, None, np.ones(3, dtype=np.intc))
    np.testing.assert_allclose(wrong_size.x, cold.x, atol=1e-8)


@pytest.mark.parametrize("seed", range(5))
def test_least_distance_form_reaches_the_same_optimum_with_the_same_duals(seed):
    """DAQP on the least-distance form (u = R x + v, identity Hessian) against DAQP on
    the QP as given: the same x, cost and working set (box then rows, the same order), a
    working set carried from one form to the other, and u = R x + v back and forth."""
    prog, x, (Q, b, A, E) = random_program(seed, n=20, m=30, n_eq=2)
    m = program_matrices(prog)
    given = daqp_solve(m)
    form = daqp_solve(m, least_distance=True)
    assert given.success and form.success
    np.testing.assert_allclose(form.x, given.x, atol=1e-9)
    np.testing.assert_array_equal(form.working_set, given.working_set)
    carried = daqp_solve(m, None, given.working_set, least_distance=True)
    np.testing.assert_allclose(carried.x, given.x, atol=1e-9)
    assert carried.iterations <= form.iterations
    ldp = LeastDistanceForm.of(m)
    np.testing.assert_allclose(ldp.R_inv.T @ Q @ ldp.R_inv, np.eye(20), atol=1e-9)
    np.testing.assert_allclose(ldp.x_of(ldp.u_of(given.x)), given.x, atol=1e-12)
    started = daqp_solve(m, given.x, least_distance=True)  # a primal start, mapped to u
    np.testing.assert_allclose(started.x, given.x, atol=1e-9)


def test_least_distance_form_of_a_singular_hessian_is_none_and_the_qp_is_solved_as_given():
    prog, x, _ = random_program(0, n=6, m=4, n_eq=1)
    m = program_matrices(prog)
    singular = dataclasses.replace(m, Q=np.diag([1.0, 1.0, 1.0, 0.0, 0.0, 0.0]))
    assert LeastDistanceForm.of(singular) is None
    as_given = daqp_solve(singular, eps_prox=-1)
    fallback = daqp_solve(singular, least_distance=True, eps_prox=-1)
    assert as_given.success == fallback.success
    np.testing.assert_allclose(fallback.x, as_given.x, atol=1e-12)
