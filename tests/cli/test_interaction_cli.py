"""``rotorphase verify`` (CLI) and ``verify()`` result keys, with reduced settings."""

import json

import pytest
from result_support import TRIM_RESIDUAL_KEYS, VERIFY_SECTOR_KEYS

from cli import main


@pytest.mark.slow
def test_verify_cli_json_keys(tmp_path, capsys):
    """The documented JSON keys are present and finite; progress goes to stderr, the table to
    stdout (quadrotor hover, 2 revolutions at 12-deg steps, 25 m grid, one trim iteration)."""
    out = tmp_path / "v.json"
    png = tmp_path / "v.png"
    rc = main(
        [
            "verify",
            "--preset",
            "quadrotor",
            "--flight",
            "hover",
            "--phases",
            "0,45,-30,60",
            "--revolutions",
            "2",
            "--time-step-deg",
            "12",
            "--grid-spacing",
            "25",
            "--harmonics",
            "6",
            "--trim-iterations",
            "1",
            "--json",
            str(out),
            "--png",
            str(png),
        ]
    )
    assert rc == 0
    cap = capsys.readouterr()
    assert "interaction: revolution" in cap.err and "sector" in cap.out
    data = json.loads(out.read_text())
    assert {"sectors", "target", "rotors", "trim", "meta"} <= set(data)
    assert len(data["sectors"]) == 9
    for s in data["sectors"]:
        assert set(VERIFY_SECTOR_KEYS) <= set(s)
        assert all(isinstance(s[k], float) for k in VERIFY_SECTOR_KEYS)
    assert len(data["rotors"]) == 4
    assert {"thrust_n", "power_w", "fast_thrust_n", "fast_power_w"} <= set(data["rotors"][0])
    assert isinstance(data["trim"]["converged"], bool)
    assert set(data["trim"]["residuals"]) == TRIM_RESIDUAL_KEYS
    assert {"settings", "wall_time_s", "engine_version"} <= set(data["meta"])
    assert data["meta"]["settings"]["n_revolutions"] == 2
    assert png.stat().st_size > 1000


def test_verify_cli_bad_input(capsys):
    """Wrong phase count and bad settings are one-line errors with exit code 2."""
    assert main(["verify", "--preset", "quadrotor", "--phases", "0,45"]) == 2
    assert "4 rotors" in capsys.readouterr().err
    assert (
        main(["verify", "--preset", "quadrotor", "--phases", "0,0,0,0", "--time-step-deg", "7"])
        == 2
    )
    assert "360 / time_step_deg" in capsys.readouterr().err
