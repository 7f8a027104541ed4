"""``rotorphase optimize --method mfsbo`` and ``--verify`` end to end, with reduced simulation
settings (2 revolutions at 12-deg steps, no trim iteration, 25 m grid, 6 harmonics): the JSON
row carries the full model's figures beside the fast path's and says where each comes from."""

from __future__ import annotations

import json

import pytest

from cli import main

BASE = [
    "optimize",
    "--preset",
    "quadrotor",
    "--flight",
    "level",
    "--speed",
    "28.33",
    "--sector",
    "port",
    "--grid-spacing",
    "25",
    "--harmonics",
    "6",
    "--revolutions",
    "2",
    "--time-step-deg",
    "12",
    "--trim-iterations",
    "0",
]
VERIFIED = (
    "verified_unsynchronized_mean_db",
    "verified_optimized_mean_db",
    "verified_reduction_db",
)


@pytest.mark.slow
def test_optimize_mfsbo_json(tmp_path, capsys):
    out = tmp_path / "o.json"
    rc = main(
        BASE + ["--method", "mfsbo", "--full-budget", "2", "--batch-size", "2", "--json", str(out)]
    )
    assert rc == 0
    cap = capsys.readouterr()
    assert "2 full-interaction evaluations" in cap.out and "verified reduction" in cap.out
    assert "2/2 full evaluations" in cap.err and "ETA" in cap.err
    d = json.loads(out.read_text())
    for k in VERIFIED:
        assert isinstance(d[k], float)
    assert d["verified_reduction_db"] == pytest.approx(
        d["verified_unsynchronized_mean_db"] - d["verified_optimized_mean_db"]
    )
    assert d["full_evaluations"] == 2 and d["fidelity"] == "full_interaction"
    assert d["model"] == "fast" and d["verified_model"] == "full_interaction"
    assert d["label"] == "port" and (d["az_min_deg"], d["az_max_deg"]) == (70.0, 110.0)
    assert d["history"]["fidelity"] == [
        "full_interaction",
        "full_interaction",
    ]  # the model that ran each
    assert d["meta"]["method"] == "mfsbo" and d["meta"]["budget"] == 2


@pytest.mark.slow
def test_optimize_sbo_verify_reports_both_figures(tmp_path):
    out = tmp_path / "o.json"
    rc = main(BASE + ["--method", "sbo", "--budget", "12", "--verify", "--json", str(out)])
    assert rc == 0
    d = json.loads(out.read_text())
    assert d["fidelity"] == "fast" and d["full_evaluations"] == 1
    for k in VERIFIED + ("reduction_db",):
        assert isinstance(d[k], float)


def test_optimize_without_verification_says_its_model(tmp_path):
    out = tmp_path / "o.json"
    rc = main(BASE[:13] + ["--method", "sbo", "--budget", "12", "--json", str(out)])
    assert rc == 0
    d = json.loads(out.read_text())
    assert d["fidelity"] == "fast" and d["model"] == "fast" and "verified_reduction_db" not in d


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--method", "mfsbo", "--phase-jitter", "3"], "--phase-jitter"),
        (["--method", "mfsbo", "--time-step-deg", "7"], "time_step_deg"),
        (["--method", "mfsbo", "--full-budget", "0"], "positive"),
    ],
)
def test_optimize_mfsbo_bad_input_exits_2(extra, message, capsys):
    args = list(BASE)
    if "--time-step-deg" in extra:
        i = args.index("--time-step-deg")
        del args[i : i + 2]
    assert main(args + extra) == 2
    assert message in capsys.readouterr().err


def test_verify_target_accepts_a_sector_name(capsys):
    assert (
        main(
            [
                "verify",
                "--preset",
                "quadrotor",
                "--flight",
                "level",
                "--phases",
                "0,0,0,0",
                "--target",
                "aft",
            ]
        )
        == 2
    )
    assert "front, port, starboard" in capsys.readouterr().err
