"""``--model frozen`` on the CLI (reduced simulation settings: 2 revolutions of 12 deg, no trim
iteration, 25 m grid, 6 harmonics)."""

import json

import pytest

from cli import main

CASE = ["--preset", "quadrotor", "--flight", "level", "--model", "frozen"]
SIM = ["--grid-spacing", "25", "--harmonics", "6", "--revolutions", "2", "--time-step-deg", "12"]


@pytest.mark.slow
def test_footprint_model_frozen_records_its_simulation(tmp_path, capsys):
    """footprint --model frozen --phases P simulates at P: the JSON's meta names the
    simulation (its phases, settings, field hash) at distance 0, and the table says so."""
    out = tmp_path / "f.json"
    rc = main(
        ["footprint", *CASE, *SIM, "--trim-iterations", "0", "--phases", "0,40,-25,70"]
        + ["--json", str(out)]
    )
    assert rc == 0
    cap = capsys.readouterr()
    assert "frozen from the full-interaction simulation at 0.0, 40.0, -25.0, 70.0" in cap.out
    meta = json.loads(out.read_text())["meta"]
    assert meta["model"] == "frozen" and meta["frozen_phase_distance_deg"] == pytest.approx(0)
    src = meta["frozen_from"]
    assert src["phases_deg"] == pytest.approx([0.0, 40.0, -25.0, 70.0])
    assert src["settings"]["n_revolutions"] == 2 and src["settings"]["time_step_deg"] == 12
    assert src["field_hash"] == meta["field_hash"]


@pytest.mark.parametrize(
    "argv, message",
    [
        (["optimize", *CASE, "--method", "mfsbo"], "--method mfsbo optimises the full model"),
        (["footprint", *CASE, "--unsynchronized", "--a-weighting"], "a weighting"),
        (["footprint", *CASE, "--unsynchronized", "--time-step-deg", "7"], "time_step_deg"),
    ],
)
def test_model_frozen_bad_input_exits_2(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err


@pytest.mark.slow
def test_verify_model_frozen_at_zero_phases_is_the_full_model(tmp_path, capsys):
    """verify --model frozen: the frozen model is simulated at zero phases with the verify's
    own settings, so verifying the phases 0 it equals the full model exactly (the frozen
    superposition is exact at its simulated phases: every sector's difference 0 to 1e-9 dB,
    distance 0); the JSON's ``frozen`` block names the simulation."""
    out = tmp_path / "v.json"
    rc = main(
        ["verify", "--preset", "quadrotor", "--flight", "level", "--model", "frozen"]
        + ["--grid-spacing", "50", "--harmonics", "4", "--revolutions", "2"]
        + ["--time-step-deg", "12", "--trim-iterations", "0", "--phases", "0,0,0,0"]
        + ["--json", str(out)]
    )
    assert rc == 0
    assert "frozen model (simulated at 0 phases" in capsys.readouterr().out
    data = json.loads(out.read_text())
    frozen = data["frozen"]
    assert frozen["frozen_phase_distance_deg"] == pytest.approx(0.0)
    assert frozen["frozen_from"]["phases_deg"] == [0.0, 0.0, 0.0, 0.0]
    assert len(frozen["sectors"]) == len(data["sectors"]) == 3
    for f in frozen["sectors"]:
        assert f["synchronized_difference_db"] == pytest.approx(0.0, abs=1e-9)
