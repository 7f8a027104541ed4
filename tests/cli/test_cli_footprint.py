"""The CLI: JSON round-trip of `footprint` and exit code 2 with one-line messages."""

import json
import subprocess
import sys

import numpy as np
import pytest

from cli import main


def test_footprint_json_round_trip(tmp_path, capsys):
    out = tmp_path / "fp.json"
    png = tmp_path / "fp.png"
    line = "footprint --preset quadrotor --flight hover --phases 0,90,0,90 --grid-spacing 5"
    rc = main([*line.split(), "--model", "analytic", "--json", str(out), "--png", str(png)])
    assert rc == 0
    data = json.loads(out.read_text())
    assert set(["x_m", "y_m", "spl_db", "unsynchronized_spl_db", "sectors", "meta"]) <= set(data)
    spl = np.array(data["spl_db"])
    assert spl.shape == (len(data["y_m"]), len(data["x_m"])) == (21, 21)
    assert len(data["sectors"]) == 9
    row = data["sectors"][0]
    for key in ("az_min_deg", "az_max_deg", "synchronized_mean_db", "unsynchronized_mean_db"):
        assert key in row
    meta = data["meta"]
    assert meta["model"] == "analytic" and meta["n_harmonics"] == 20
    assert meta["phases_deg"] == [0.0, 90.0, 0.0, 90.0]
    assert meta["atmosphere"]["isa_offset_k"] == 8.0
    # the printed table carries the same numbers as the JSON
    printed = capsys.readouterr().out
    assert f"{row['synchronized_mean_db']:.1f}" in printed
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize(
    "argv, message",
    [
        (["footprint", "--preset", "octo", "--unsynchronized"], "unknown preset"),
        (["footprint", "--phases", "0,90,0"], "4 rotors"),
        (["footprint", "--phases", "0,nan,0,0"], "NaN"),
        (["footprint", "--phases", "0,a,0,0"], "numbers"),
        (["footprint"], "required"),
        (["footprint", "--phases", "0,0,0,0", "--grid-spacing", "-1"], "spacing"),
    ],
)
def test_bad_input_exits_2_with_one_line(argv, message):
    proc = subprocess.run(
        [sys.executable, "-m", "cli", *argv], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in proc.stderr


def test_footprint_defaults_to_the_fast_path(tmp_path):
    out = tmp_path / "fast.json"
    assert main(["footprint", "--unsynchronized", "--grid-spacing", "10", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["meta"]["model"] == "fast" and data["meta"]["phases_deg"] is None
    assert np.array_equal(np.array(data["spl_db"]), np.array(data["unsynchronized_spl_db"]))


@pytest.mark.slow
def test_footprint_broadband_totals_and_no_broadband(tmp_path):
    """Broadband is on by default: the footprint adds ``broadband_spl_db`` and the totals
    (tonal + broadband mean squares: never below either part, phase-independent broadband), the
    sector rows their total means and total reduction; ``--no-broadband`` gives the tonal-only
    document with the same tonal numbers."""
    on, off = tmp_path / "on.json", tmp_path / "off.json"
    line = "footprint --preset quadrotor --flight hover --phases 0,90,0,90 --grid-spacing 10"
    assert main([*line.split(), "--json", str(on)]) == 0
    assert main([*line.split(), "--no-broadband", "--json", str(off)]) == 0
    a, b = json.loads(on.read_text()), json.loads(off.read_text())
    assert set(a) - set(b) == {"broadband_spl_db", "total_spl_db", "total_unsynchronized_spl_db"}
    assert "broadband" in a["meta"] and "broadband" not in b["meta"]
    for key in ("spl_db", "unsynchronized_spl_db"):
        assert a[key] == b[key]
    bb, tot = np.array(a["broadband_spl_db"]), np.array(a["total_spl_db"])
    tot_u, ton = np.array(a["total_unsynchronized_spl_db"]), np.array(a["spl_db"])
    np.testing.assert_allclose(10 ** (tot / 10), 10 ** (ton / 10) + 10 ** (bb / 10), rtol=1e-9)
    assert np.all(tot_u >= np.array(a["unsynchronized_spl_db"]))
    for ra, rb in zip(a["sectors"], b["sectors"], strict=True):
        assert {k: v for k, v in ra.items() if not k.startswith("total_")} == rb
        assert ra["total_reduction_db"] == pytest.approx(
            ra["total_unsynchronized_mean_db"] - ra["total_synchronized_mean_db"]
        )
    # a positive floor compresses every level difference: |d total| <= |d tonal| pointwise
    d_total = np.abs(tot - tot_u)
    d_tonal = np.abs(ton - np.array(a["unsynchronized_spl_db"]))
    assert np.all(d_total <= d_tonal + 1e-9)
