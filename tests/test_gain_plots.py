"""Fig. 4 and 5 read the gains the servos apply (the servo command), phases marked."""

import numpy as np

from fallctl.app.gain_plots import applied_gain_peaks, phase_spans, write_gain_figures
from fallctl.app.outputs import _save
from fallctl.systems.servo import ServoCommand


def _logs():
    """Three joints at 1 ms: stiff gains in PRE, the QP's in IMPACT/TRACK, stiff in REST."""
    t = np.arange(0, 0.030, 0.001)
    n = 3
    stiff_K, stiff_B = np.array([400.0, 300.0, 50.0]), np.array([40.0, 30.0, 5.0])
    commands = []
    for tk in t:
        if 0.010 <= tk < 0.020:  # adaptive: the QP's gains, lower, one above the stiff B
            K, B = np.array([20.0, 0.0, 5.0]), np.array([2.0, 0.5, 8.0])
        else:
            K, B = stiff_K, stiff_B
        commands.append(ServoCommand(np.zeros(n), np.zeros(n), K, B, np.zeros(n)).to_vector())
    t_phase = np.arange(0, 0.030, 0.005)
    phase = np.array([0, 0, 1, 2, 3, 3], float)[:, None]
    state = np.zeros((len(t), 2 * n))
    return {
        "servo_command": (t, np.array(commands)),
        "phase": (t_phase, phase),
        "state": (t, state),
    }


def test_applied_gain_peaks_are_the_servo_commands():
    peaks = applied_gain_peaks(_logs(), ["a", "b", "c"])
    assert peaks["peak_applied_stiffness_Nm_per_rad"] == {"a": 400.0, "b": 300.0, "c": 50.0}
    # c's adaptive damping (8) exceeds its stiff one (5): the peak is the QP's.
    assert peaks["peak_applied_damping_Nms_per_rad"] == {"a": 40.0, "b": 30.0, "c": 8.0}
    assert applied_gain_peaks({}, ["a"])["peak_applied_damping_Nms_per_rad"] == {}


def test_phase_spans_cover_the_run_without_gaps():
    spans = phase_spans(_logs())
    assert [p for _, _, p in spans] == [0, 1, 2, 3]
    assert spans[0][0] == 0.0 and spans[-1][1] == _logs()["state"][0][-1]
    for (_, end, _), (start, _, _) in zip(spans[:-1], spans[1:], strict=True):
        assert end == start
    assert spans[1][:2] == (0.010, 0.015)


def test_gain_figures_are_written(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = write_gain_figures(plt, _save, tmp_path, _logs(), "abc", ["a", "c"], 0.012, "t")
    assert [p.name for p in written] == ["fig4_stiffness.png", "fig5_damping.png"]
    assert all(p.stat().st_size > 1000 for p in written)
    assert write_gain_figures(plt, _save, tmp_path, {}, "abc", ["a"], None, "t") == []
