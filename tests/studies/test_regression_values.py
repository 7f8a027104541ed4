"""Regression values, not physics: the numbers ``rotorphase footprint --json`` and
``rotorphase optimize --json`` print for the paper cases must not move when the code is
reorganised. The expected values were captured from main at the commit recorded in
``regression_values.json`` (before the ``studies`` core existed); the same inputs must give the
same numbers to 1e-9 dB."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cli import main

VALUES = json.loads((Path(__file__).with_name("regression_values.json")).read_text())
TOL_DB = 1e-9


def _run(tmp_path, name):
    case = VALUES["cli"][name]
    out = tmp_path / f"{name}.json"
    assert main([*case["argv"], "--json", str(out)]) == 0
    return case, json.loads(out.read_text())


@pytest.mark.slow
@pytest.mark.parametrize("name", [k for k in VALUES["cli"] if k.startswith("footprint_")])
def test_footprint_numbers_unchanged(tmp_path, name):
    case, doc = _run(tmp_path, name)
    assert len(doc["sectors"]) == len(case["sectors"])
    for got, want in zip(doc["sectors"], case["sectors"], strict=True):
        assert got["label"] == want["label"] and got["n_observers"] == want["n_observers"]
        for key, value in want.items():
            if key.endswith("_db"):
                assert got[key] == pytest.approx(value, abs=TOL_DB), (want["label"], key)
    spl, uns = np.array(doc["spl_db"]), np.array(doc["unsynchronized_spl_db"])
    assert float(spl.mean()) == pytest.approx(case["spl_db_mean"], abs=TOL_DB)
    assert float(spl[0, 0]) == pytest.approx(case["spl_db_00"], abs=TOL_DB)
    assert float(uns.mean()) == pytest.approx(case["unsync_mean"], abs=TOL_DB)


@pytest.mark.slow
@pytest.mark.parametrize("name", [k for k in VALUES["cli"] if k.startswith("optimize_")])
def test_optimize_row_unchanged(tmp_path, name):
    case, row = _run(tmp_path, name)
    for key, value in case["row"].items():
        if key == "phases_deg":
            assert row[key] == pytest.approx(value, abs=1e-9)
        else:
            assert row[key] == pytest.approx(value, abs=TOL_DB), key
