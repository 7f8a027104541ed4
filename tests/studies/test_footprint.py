"""The footprint type, the sector-level routine (paper eq. 12), the renderer, and the import
boundary of the application core."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from engine.acoustics.metrics import spl_db
from engine.case import compute_field, paper_case
from engine.observers import Sector
from studies.footprint import Footprint, footprint, sector_levels


@pytest.fixture(scope="module")
def field():
    return compute_field(paper_case("quadrotor", "hover", grid_spacing_m=5.0))


def test_import_loads_no_web_database_or_plotting_package():
    code = (
        "import sys, engine, optimizer, studies, studies.footprint, studies.sector, "
        "studies.render, studies.meta, studies.verification\n"
        "bad = [m for m in ('fastapi', 'starlette', 'sqlalchemy', 'uvicorn', 'matplotlib') "
        "if m in sys.modules]\n"
        "print(','.join(bad))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_sector_levels_is_eq_12(field):
    """Eq. 12: the sector mean is the arithmetic mean of the SPL in dB over the sector's
    observers; checked against a direct masked computation, with the energy mean beside it."""
    pts = field.plane.points_m
    phases = np.radians([0.0, 90.0, 0.0, 90.0])
    sync = spl_db(field.spectra.mean_square_pa2(phases))
    uns = spl_db(field.spectra.unsynchronized_mean_square_pa2())
    sector = Sector.from_degrees(-20, 20)
    inside = np.abs(np.degrees(np.arctan2(pts[:, 1], pts[:, 0]))) <= 20 + 1e-9
    lv = sector_levels(sector, pts, sync, uns)
    assert lv.n_observers == int(inside.sum())
    assert lv.synchronized_mean_db == pytest.approx(float(np.mean(sync[inside])), abs=1e-12)
    assert lv.unsynchronized_mean_db == pytest.approx(float(np.mean(uns[inside])), abs=1e-12)
    e = 10 * np.log10(np.mean(10 ** (sync[inside] / 10)))
    assert lv.synchronized_energy_mean_db == pytest.approx(e, abs=1e-12)
    assert lv.synchronized_max_db == pytest.approx(sync[inside].max())
    assert lv.reduction_db == pytest.approx(lv.unsynchronized_mean_db - lv.synchronized_mean_db)
    far = sector_levels(Sector.from_degrees(-20, 20, r_min_m=500, r_max_m=600), pts, sync, uns)
    assert far.n_observers == 0 and far.synchronized_mean_db is None and far.reduction_db is None


def test_footprint_document_round_trip(field):
    phases = np.radians([0.0, 90.0, 0.0, 90.0])
    target = Sector.from_degrees(-20, 20)
    fp = footprint(field, phases, target=target)
    doc = json.loads(json.dumps(fp.to_json(), allow_nan=False))
    assert set(doc) == {"x_m", "y_m", "z_m", "spl_db", "unsynchronized_spl_db", "sectors", "meta"}
    assert np.array(doc["spl_db"]).shape == (len(doc["y_m"]), len(doc["x_m"])) == (21, 21)
    assert len(doc["sectors"]) == 9 and doc["meta"]["phases_deg"] == [0.0, 90.0, 0.0, 90.0]
    assert doc["meta"]["field_hash"] == field.case.field_hash()
    back = Footprint.from_json(doc)
    assert back.to_json() == doc
    assert back.target is not None and back.target.az_max_deg == pytest.approx(20.0)
    assert np.array_equal(back.map_db("difference"), fp.spl_db - fp.unsynchronized_spl_db)
    unsync = footprint(field, None)
    assert unsync.meta["synchronized"] is False and unsync.meta["phases_deg"] is None
    assert np.array_equal(unsync.spl_db, unsync.unsynchronized_spl_db)
    with pytest.raises(ValueError, match="map must be one of"):
        fp.map_db("optimized")  # type: ignore[arg-type]


def test_renderer_returns_png_and_leaves_the_backend_alone():
    """The renderer draws with the object API: the caller's backend stays what it chose, and
    pyplot is never imported."""
    code = (
        "import sys, matplotlib\n"
        "matplotlib.use('svg')\n"
        "from engine.case import compute_field, paper_case\n"
        "from studies.footprint import footprint\n"
        "from studies.render import footprint_png\n"
        "f = compute_field(paper_case('quadrotor', 'hover', grid_spacing_m=10.0))\n"
        "fp = footprint(f, [0.0, 1.5, 0.0, 1.5])\n"
        "pngs = [footprint_png(fp, which) for which in "
        "('synchronized', 'unsynchronized', 'difference')]\n"
        "assert all(p[:8] == b'\\x89PNG\\r\\n\\x1a\\n' and len(p) > 10000 for p in pngs)\n"
        "print(matplotlib.get_backend(), 'matplotlib.pyplot' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["svg", "False"]


def test_verification_compares_both_models_sector_by_sector(field):
    """The full-against-fast comparison is eq. 12 per model over the same observers:
    differences full - fast, reductions unsynchronised - synchronised; an empty sector gives
    nulls, not NaN."""
    from studies.verification import compare

    pts = field.plane.points_m
    n = len(pts)
    ramp = np.linspace(0.0, 1.0, n)
    maps = {
        "full_synchronized": 61.0 + ramp,
        "full_unsynchronized": np.full(n, 70.0),
        "fast_synchronized": 60.0 + ramp,
        "fast_unsynchronized": np.full(n, 69.5),
    }
    sector = Sector.from_degrees(-20, 20)
    c = compare(sector, pts, maps).to_json()
    inside = sector.contains(pts)
    assert c["full_synchronized_mean_db"] == pytest.approx(61.0 + ramp[inside].mean())
    assert c["synchronized_difference_db"] == pytest.approx(1.0)
    assert c["unsynchronized_difference_db"] == pytest.approx(0.5)
    assert c["fast_reduction_db"] == pytest.approx(9.5 - ramp[inside].mean())
    empty = compare(Sector.from_degrees(-20, 20, r_min_m=500, r_max_m=600), pts, maps).to_json()
    assert empty["full_synchronized_mean_db"] is None and empty["full_reduction_db"] is None
    assert empty["synchronized_difference_db"] is None
