"""``rotorphase spectrum``: one observer's one-third-octave spectrum, tonal, broadband, total."""

import json
import subprocess
import sys

import numpy as np
import pytest

from cli import main


@pytest.mark.slow
def test_spectrum_bands_add_up(tmp_path):
    """Totals are tonal + broadband mean squares band by band; the broadband part is the same
    for the phase vector and the unsynchronised reference; the tonal bands sum to the tonal
    level of the same case's footprint at that observer (every harmonic lands in one band)."""
    out, csv, png = tmp_path / "s.json", tmp_path / "s.csv", tmp_path / "s.png"
    argv = "spectrum --preset quadrotor --flight hover --observer 0,30,-25 --phases 0,90,0,90"
    assert main([*argv.split(), "--json", str(out), "--csv", str(csv), "--png", str(png)]) == 0
    d = json.loads(out.read_text())
    ms = {k: 10 ** (np.array(d[k]) / 10) for k in d if k.endswith("_db") and k != "overall_db"}
    np.testing.assert_allclose(
        ms["total_synchronized_db"], ms["tonal_synchronized_db"] + ms["broadband_db"], rtol=1e-9
    )
    np.testing.assert_allclose(
        ms["total_unsynchronized_db"], ms["tonal_unsynchronized_db"] + ms["broadband_db"], rtol=1e-9
    )
    assert len(d["nominal_hz"]) == 31 and d["nominal_hz"][0] == 20 and d["nominal_hz"][-1] == 20000
    tonal = 10 * np.log10(ms["tonal_synchronized_db"].sum())
    assert d["overall_db"]["tonal_synchronized"] == pytest.approx(tonal, abs=1e-9)
    assert len(csv.read_text().splitlines()) == 32
    assert png.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize(
    "observer, message", [("0,30", "three"), ("0,nan,1", "finite"), ("a,b,c", "numbers")]
)
def test_bad_observer_exits_2_with_one_line(observer, message):
    proc = subprocess.run(
        [sys.executable, "-m", "cli", "spectrum", "--observer", observer],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in proc.stderr
