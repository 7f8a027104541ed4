"""Exports: the footprint CSV and netCDF read back equal the CLI's JSON document; the
optimiser history and sweep tables as CSV; the one plot style's files."""

from __future__ import annotations

import csv
import io
import json

import numpy as np
import pytest

from cli import main
from studies import exports
from studies.footprint import Footprint
from studies.render import convergence_png, footprint_png, layout_png, sector_file_name

#: The CLI's export options and the files they write.
OUTPUTS = (("json", "fp.json"), ("csv", "fp.csv"), ("netcdf", "fp.nc"))


@pytest.fixture(scope="module")
def footprint_doc(tmp_path_factory):
    """The real `footprint --json` document (5 m grid, analytic model) and its CLI exports."""
    d = tmp_path_factory.mktemp("fp")
    line = "footprint --preset quadrotor --flight hover --phases 0,90,0,90 --grid-spacing 5"
    outputs = [f"--{kind}={d / name}" for kind, name in OUTPUTS]
    rc = main([*line.split(), "--model", "analytic", *outputs])
    assert rc == 0
    return d, json.loads((d / "fp.json").read_text())


GRID_KEYS = ("x_m", "y_m", "spl_db", "unsynchronized_spl_db")
#: with broadband (the CLI's default) the grids that follow the tonal ones
BROADBAND_KEYS = ("broadband_spl_db", "total_spl_db", "total_unsynchronized_spl_db")


def test_cli_footprint_csv_reads_back_equal_to_the_json(footprint_doc):
    d, doc = footprint_doc
    text = (d / "fp.csv").read_text()
    header = text.splitlines()[0]
    assert header == "x_m,y_m,z_m,spl_db,unsynchronized_spl_db," + ",".join(BROADBAND_KEYS)
    assert len(text.splitlines()) == 1 + len(doc["x_m"]) * len(doc["y_m"])
    back = exports.read_footprint_csv(text)
    for k in GRID_KEYS + BROADBAND_KEYS:  # repr floats: exact, well within float precision
        np.testing.assert_array_equal(np.asarray(back[k]), np.asarray(doc[k]), err_msg=k)
    assert back["z_m"] == doc["z_m"]


def test_cli_footprint_netcdf_reads_back_equal_to_the_json(footprint_doc):
    from scipy.io import netcdf_file

    d, doc = footprint_doc
    data = (d / "fp.nc").read_bytes()
    back = exports.read_footprint_netcdf(data)
    for k in GRID_KEYS + BROADBAND_KEYS:
        np.testing.assert_array_equal(np.asarray(back[k]), np.asarray(doc[k]), err_msg=k)
    assert back["z_m"] == doc["z_m"]
    assert back["sectors"] == doc["sectors"] and back["meta"] == doc["meta"]
    nc = netcdf_file(io.BytesIO(data), "r", mmap=False)
    try:  # CF: conventions, units, axes, dimension order (y, x)
        assert nc.Conventions == b"CF-1.8"
        assert nc.variables["x"].units == b"m" and nc.variables["x"].axis == b"X"
        assert nc.variables["y"].units == b"m" and nc.variables["y"].axis == b"Y"
        assert nc.variables["spl_db"].units == b"dB"
        assert nc.variables["spl_db"].reference_pressure == b"20 uPa"
        assert nc.variables["spl_db"].dimensions == ("y", "x")
    finally:
        nc.close()


def test_footprint_csv_rejects_a_grid_of_the_wrong_shape():
    doc = {
        "x_m": [0.0, 1.0],
        "y_m": [0.0],
        "z_m": -1.0,
        "spl_db": [[1.0]],
        "unsynchronized_spl_db": [[1.0, 2.0]],
    }
    with pytest.raises(ValueError, match="shape"):
        exports.footprint_csv(doc)


def test_history_csv_columns_and_values():
    hist = {"x_deg": [[0.0, 10.5], [5.0, -3.25]], "fun": [70.1, 68.2]}
    text = exports.history_csv(hist, "analytic")
    rows = list(csv.reader(io.StringIO(text)))
    assert rows[0] == ["nfev", "x_deg_1", "x_deg_2", "fun", "fidelity"]
    assert rows[1] == ["1", "0.0", "10.5", "70.1", "analytic"]
    assert rows[2] == ["2", "5.0", "-3.25", "68.2", "analytic"]
    two = exports.history_rows({**hist, "fidelity": ["low", "high"]}, "analytic")
    assert [r["fidelity"] for r in two] == ["low", "high"]


def test_sweep_csv_one_row_per_case():
    rows = [
        {
            "job_id": 3,
            "status": "succeeded",
            "vehicle": "quadrotor",
            "flight_mode": "hover",
            "airspeed_m_s": 0.0,
            "sector": "hover_000",
            "az_min_deg": -20.0,
            "az_max_deg": 20.0,
            "unsynchronized_mean_db": 69.5,
            "optimized_mean_db": 60.1,
            "reduction_db": 9.4,
            "max_increase_elsewhere_db": 5.2,
            "phases_deg": [0.0, 90.0, 0.0, 90.0],
        },
    ]
    out = list(csv.DictReader(io.StringIO(exports.sweep_csv(rows))))
    assert tuple(out[0]) == exports.SWEEP_COLUMNS
    assert out[0]["reduction_db"] == "9.4" and out[0]["phases_deg"] == "0.0;90.0;0.0;90.0"


def _png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def test_figures_render_and_file_names_sort_in_sector_order(footprint_doc):
    _, doc = footprint_doc
    fp = Footprint.from_json(doc)
    for png in (
        footprint_png(fp, highlight=fp.sectors[0].sector, outline_sectors=True),
        footprint_png(fp, "difference"),
        convergence_png(
            exports.history_rows({"x_deg": [[0, 1]] * 3, "fun": [3.0, 1.0, 2.0]}, "fast")
        ),
        layout_png([[1, 1, 0], [-1, 1, 0]], 0.3, [0.0, 45.0]),
    ):
        w, h = _png_size(png)
        assert w > 300 and h > 200
    names = [sector_file_name(k + 1, s["label"]) for k, s in enumerate(doc["sectors"])]
    assert sorted(names) == names and len(set(names)) == len(names)


def test_cli_optimize_writes_convergence_png_and_history_csv(tmp_path):
    png, hist, js = tmp_path / "conv.png", tmp_path / "h.csv", tmp_path / "o.json"
    line = "optimize --preset quadrotor --flight hover --model analytic --grid-spacing 5"
    outputs = ["--convergence-png", str(png), "--history-csv", str(hist), "--json", str(js)]
    rc = main([*line.split(), "--sector=-20:20", "--budget", "6", *outputs])
    assert rc == 0
    w, h = _png_size(png.read_bytes())
    assert w > 300 and h > 200
    rows = list(csv.DictReader(io.StringIO(hist.read_text())))
    row = json.loads(js.read_text())
    assert [int(r["nfev"]) for r in rows] == list(range(1, row["nfev"] + 1))
    assert [float(r["fun"]) for r in rows] == row["history"]["fun"]
    assert {r["fidelity"] for r in rows} == {"analytic"}
    assert min(float(r["fun"]) for r in rows) == pytest.approx(row["optimized_mean_db"], abs=1e-9)


def test_tonal_only_csv_keeps_todays_columns() -> None:
    """A tonal-only footprint (``--no-broadband``) exports exactly today's five CSV columns."""
    doc = {
        "x_m": [0.0, 1.0],
        "y_m": [0.0],
        "z_m": -25.0,
        "spl_db": [[60.0, 61.0]],
        "unsynchronized_spl_db": [[62.0, 63.0]],
    }
    text = exports.footprint_csv(doc)
    assert text.splitlines()[0] == "x_m,y_m,z_m,spl_db,unsynchronized_spl_db"
    assert exports.read_footprint_csv(text)["spl_db"] == doc["spl_db"]
