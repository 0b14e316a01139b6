"""`fallctl inspect`: the planner's quantities at the impact."""

import json

import numpy as np

from fallctl.app.cli import main


def test_inspect_dumps_every_stage(tmp_path, capsys):
    path = tmp_path / "dump.json"
    assert main(["inspect", "--at", "impact", "--json", str(path)]) == 0
    out = capsys.readouterr().out
    assert "FDQP: k =" in out and "LMPC rh" in out and "recombined CoM" in out
    d = json.loads(path.read_text())
    for key in ("q", "v", "M", "com_m", "com_velocity_mps", "fdqp", "lmpc", "trajectory"):
        assert key in d
    M = np.array(d["M"])
    assert M.shape == (40, 40) and np.allclose(M, M.T)
    A_L, L = np.array(d["A_L"]), np.array(d["angular_momentum_Nms"])
    assert A_L.shape == (3, 40) and "angular momentum about the CoM L" in out
    np.testing.assert_allclose(A_L @ np.array(d["v"]), L, atol=1e-9 * np.linalg.norm(L))
    for limb in ("lh", "rh", "lf", "rf"):
        e = d["limbs"][limb]
        for key in (
            "joints",
            "tau_min_Nm",
            "tau_max_Nm",
            "H_c",
            "J_c",
            "Lambda_c",
            "C_c",
            "d_c_N",
            "mu",
            "E_c",
            "G_c",
            "h_c_N",
            "vertices_N",
        ):
            assert key in e, (limb, key)
        G, h, V = np.array(e["G_c"]), np.array(e["h_c_N"]), np.array(e["vertices_N"])
        assert np.all(G @ V.T <= h[:, None] + 1e-6 * np.abs(h).max())
    # the recombined plan brakes the CoM (eq. 37)
    sdot = np.array(d["trajectory"]["sdot_mps"])
    assert np.linalg.norm(sdot[-1]) < 0.1 * np.linalg.norm(sdot[0])


def test_inspect_bad_time(capsys):
    assert main(["inspect", "--at", "soon"]) == 2
    assert "--at must be 'impact' or a time" in capsys.readouterr().err
