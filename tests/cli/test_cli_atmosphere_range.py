"""The CLI refuses an atmosphere outside its documented range (docs/aero.md, "Input ranges":
ISA ambient temperature T = T0 - L h + dT within 183 .. 333 K) with exit 2 and one line."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def test_trim_at_isa_minus_60_k_and_11_km_exits_2_with_one_line():
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "cli",
            "trim",
            "--preset",
            "quadrotor",
            "--flight",
            "hover",
            "--altitude",
            "11000",
            "--isa-offset",
            "-60",
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "temperature_k 156.65" in lines[0] and "[183, 333]" in lines[0]
