"""Regression values, not physics: the numbers an optimisation job and a fast-path
verification job report (result row, footprint artifact, verification means) must not move
when the code is reorganised. Expected values: ``tests/studies/regression_values.json``,
captured from main at the commit it records. Each result and verification value carries its
own tolerance, derived from rounding-level changes of the computation
(``tests/regression_support.py``); the footprint maps were stored rounded to 1e-3 dB, so their
summaries are compared to 1e-3 dB."""

from __future__ import annotations

import numpy as np
import pytest
from regression_support import (
    STORED_ROUNDED_DB,
    check,
    load_values,
    row_values,
    stored_api_values,
)
from service_support import make_settings

from service.crud import optimization_payload
from service.physics import run_optimization, run_verification
from service.schemas.case import OptimizationRequest

VALUES = load_values()["api"]


def _quiet(fraction, message="", *, force=False):  # service.progress.Progress's signature
    pass


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(VALUES))
def test_job_numbers_unchanged(tmp_path, name):
    make_settings(tmp_path)
    want = VALUES[name]
    payload = optimization_payload(OptimizationRequest.model_validate(want["body"]))
    result, artifacts = run_optimization(payload, _quiet)
    assert result["n_observers"] == want["result"]["n_observers"]
    fp = artifacts["footprint"]
    sync, uns = np.array(fp["spl_db"]), np.array(fp["unsynchronized_spl_db"])
    assert list(sync.shape) == want["footprint"]["shape"]
    summary = {
        "optimized_mean": float(sync.mean()),
        "optimized_00": float(sync[0, 0]),
        "unsynchronized_mean": float(uns.mean()),
    }
    for key, value in summary.items():
        assert value == pytest.approx(want["footprint"][key], abs=STORED_ROUNDED_DB), key
    ver = run_verification(
        {**payload, "phases_deg": result["phases_deg"], "requested_model": "fast"}, _quiet
    )
    assert ver["verified_model"] == want["verification"]["verified_model"]
    got = {f"result/{k}": v for k, v in row_values(result).items()}
    got.update({f"verification/{k}": v for k, v in row_values(ver).items() if k.endswith("_db")})
    assert check(got, stored_api_values(want), want["tolerances"]) == []
