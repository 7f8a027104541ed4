"""Regression values, not physics: the numbers an optimisation job and a fast-path
verification job report (result row, footprint artifact, verification means) must not move
when the code is reorganised. Expected values: ``tests/studies/regression_values.json``,
captured from main at the commit it records. The footprint maps were stored rounded to 1e-3 dB
then, so their summaries are compared to 1e-3 dB; everything else to 1e-9 dB."""

from __future__ import annotations

import json

import numpy as np
import pytest
from service_support import REPO, make_settings

from service.crud import optimization_payload
from service.physics import run_optimization, run_verification
from service.schemas.case import OptimizationRequest

VALUES = json.loads((REPO / "tests" / "studies" / "regression_values.json").read_text())["api"]


def _quiet(fraction, message="", *, force=False):  # service.progress.Progress's signature
    pass


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(VALUES))
def test_job_numbers_unchanged(tmp_path, name):
    make_settings(tmp_path)
    want = VALUES[name]
    payload = optimization_payload(OptimizationRequest.model_validate(want["body"]))
    result, artifacts = run_optimization(payload, _quiet)
    for key, value in want["result"].items():
        assert result[key] == pytest.approx(value, abs=1e-9), key
    fp = artifacts["footprint"]
    sync, uns = np.array(fp["spl_db"]), np.array(fp["unsynchronized_spl_db"])
    assert list(sync.shape) == want["footprint"]["shape"]
    assert float(sync.mean()) == pytest.approx(want["footprint"]["optimized_mean"], abs=1e-3)
    assert float(sync[0, 0]) == pytest.approx(want["footprint"]["optimized_00"], abs=1e-3)
    assert float(uns.mean()) == pytest.approx(want["footprint"]["unsynchronized_mean"], abs=1e-3)
    ver = run_verification(
        {**payload, "phases_deg": result["phases_deg"], "requested_model": "fast"}, _quiet
    )
    for key, value in want["verification"].items():
        if key.endswith("_db"):
            assert ver[key] == pytest.approx(value, abs=1e-9), key
        else:
            assert ver[key] == value, key
