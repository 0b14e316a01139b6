"""Faults in the running diagram: failed QPs and failed planning steps are held, counted
and logged; the simulation goes on."""

import dataclasses
import logging

from fallctl.app.simulate import run_fall
from fallctl.config import load_scenario
from fallctl.maths.planner import LMPC_FAILED, ReducedModelPlanner
from fallctl.maths.wbqp.qp import WholeBodyQP


def test_failed_qp_ticks_hold_the_last_command(monkeypatch, caplog):
    solve = WholeBodyQP.solve
    calls = {"n": 0}

    def flaky(self, *args, **kwargs):
        result = solve(self, *args, **kwargs)
        calls["n"] += 1
        if kwargs.get("adaptive") and calls["n"] % 3 == 0:
            return dataclasses.replace(result, success=False, status="injected failure")
        return result

    monkeypatch.setattr(WholeBodyQP, "solve", flaky)
    with caplog.at_level(logging.WARNING, logger="fallctl.wbc"):
        r = run_fall(load_scenario(), "adaptive-mpc", duration=0.7, replay=False, plots=False)
    s = r.summary
    assert s["qp_failures"] > 5 and not s["nan_detected"] and s["error"] is None
    assert s["qp_failure_events"][0][2] == "injected failure"
    assert "whole-body QP failed" in caplog.text and "holding" in caplog.text
    assert max(s["peak_strike_force_N"].values()) == 0.0


def test_failed_planning_steps_keep_the_last_plan(monkeypatch, caplog):
    brake = ReducedModelPlanner.brake
    calls = {"n": 0}

    def flaky(self, snapshot, step, **kwargs):
        calls["n"] += 1
        if calls["n"] > 1 and calls["n"] % 2 == 0:
            step.reason, step.cause = "LMPC: injected infeasible polytope", LMPC_FAILED
            return None
        return brake(self, snapshot, step, **kwargs)

    monkeypatch.setattr(ReducedModelPlanner, "brake", flaky)
    with caplog.at_level(logging.WARNING, logger="fallctl.planner"):
        r = run_fall(load_scenario(), "adaptive-mpc", duration=0.7, replay=False, plots=False)
    s = r.summary
    assert s["planner_fallbacks"] >= 5 and s["planner_plans"] >= 5
    assert s["planner_fallback_events"][0][1] == "LMPC: injected infeasible polytope"
    assert s["planner_fallbacks_lmpc"] == s["planner_fallbacks"]
    assert "holding the last plan" in caplog.text
    assert not s["nan_detected"] and s["error"] is None


def test_without_any_plan_the_impact_phase_holds(monkeypatch, caplog):
    def never(self, snapshot, step, **kwargs):
        step.reason = "LMPC: injected"

    monkeypatch.setattr(ReducedModelPlanner, "brake", never)
    with caplog.at_level(logging.WARNING, logger="fallctl.planner"):
        r = run_fall(load_scenario(), "adaptive-mpc", duration=0.5, replay=False, plots=False)
    assert r.summary["planner_plans"] == 0 and "no plan yet" in caplog.text
    assert r.summary["final_phase"] == "impact"  # gains only, no plan to track
    assert not r.summary["nan_detected"] and r.summary["qp_failures"] == 0
