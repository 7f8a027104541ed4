"""studies.multifidelity: the full-interaction objective, the frozen-interaction superposition
and the mfsbo row (reduced simulation settings: 2 revolutions at 12-deg steps, no trim
iteration, 25 m grid, 6 harmonics; they test the wiring, not the physics)."""

from __future__ import annotations

import numpy as np
import pytest

from engine.case import compute_field, paper_case
from studies.multifidelity import (
    SimulationSettings,
    frozen_objective,
    full_sector_evaluation,
    optimize_sector_full,
    verify_row,
)
from studies.sector import SectorProblem, optimize_sector

SIM = SimulationSettings(revolutions=2, time_step_deg=12.0, trim_iterations=0)


@pytest.fixture(scope="module")
def level():
    case = paper_case("quadrotor", "level", model="fast", grid_spacing_m=25.0, n_harmonics=6)
    field = compute_field(case)
    port = next(s for s in case.sectors if s.label == "port")
    return case, field, port


@pytest.fixture(scope="module")
def evaluation(level):
    case, _, port = level
    return full_sector_evaluation(case, port, np.radians([0.0, 40.0, -25.0, 70.0]), SIM)


@pytest.mark.slow
def test_frozen_superposition_is_exact_at_the_simulated_phases(level, evaluation):
    """Issue test: the frozen-interaction model equals the simulation at its phases (1e-6 dB),
    also shifted by whole blade passages (the same physical rotor positions)."""
    _, field, _ = level
    frozen = frozen_objective(evaluation, field.n_blades)
    ph = evaluation["phases_rad"]
    passages = np.array([0.0, np.pi, -np.pi, 2 * np.pi])  # B = 2: a passage is 180 deg
    values = frozen(np.stack([ph, ph + passages]))
    assert abs(values[0] - evaluation["synchronized_mean_db"]) < 1e-6
    assert abs(values[1] - evaluation["synchronized_mean_db"]) < 1e-6
    # elsewhere it is a different field, with the interaction harmonics the fast path lacks
    other = frozen(ph[None, :] + np.radians([0.0, 30.0, 0.0, 0.0]))[0]
    assert abs(other - values[0]) > 0.01
    assert evaluation["spectra"].harmonics.tolist() == list(range(1, 7))


@pytest.mark.slow
def test_full_evaluation_matches_verify_on_the_whole_plane(level, evaluation):
    """Acoustics at the sector's observers only give the sector means of the full plane."""
    from engine.acoustics.metrics import mean_db
    from engine.interaction.verify import verify

    case, _, port = level
    out = verify(
        case,
        evaluation["phases_rad"],
        settings=SIM.interaction_settings(),
        trim_interaction=False,
    )
    mask = port.mask(case.plane.points_m)
    spl = out["spl_db"]
    assert float(mean_db(spl["full_synchronized"][mask])) == pytest.approx(
        evaluation["synchronized_mean_db"], abs=1e-9
    )
    assert float(mean_db(spl["full_unsynchronized"][mask])) == pytest.approx(
        evaluation["unsynchronized_mean_db"], abs=1e-9
    )


@pytest.mark.slow
def test_mfsbo_row_reports_both_models(level):
    _, field, port = level
    messages = []
    row = optimize_sector_full(
        field,
        port,
        full_budget=3,
        batch_size=2,
        simulation=SIM,
        progress=lambda f, m: messages.append((f, m)),
        include_history=True,
    )
    assert row["full_evaluations"] == 3 and row["fidelity"] == "full_interaction"
    assert row["model"] == "fast" and row["verified_model"] == "full_interaction"
    h = row["history"]
    assert len(h["fun"]) == 3 and h["fidelity"] == ["full_interaction"] * 3
    # the verified figures are those of the best simulation
    i = int(np.argmin(h["fun"]))
    assert row["verified_optimized_mean_db"] == pytest.approx(h["fun"][i])
    assert row["verified_unsynchronized_mean_db"] == pytest.approx(
        h["full_unsynchronized_mean_db"][i]
    )
    assert row["verified_reduction_db"] == pytest.approx(
        row["verified_unsynchronized_mean_db"] - row["verified_optimized_mean_db"]
    )
    # the standard keys are the fast path's figures for the same phases
    fast = SectorProblem(field, port).row(np.array(row["phases_deg"][1:]))
    assert row["optimized_mean_db"] == pytest.approx(fast["optimized_mean_db"])
    # progress counts full evaluations, with an ETA once one has been measured
    assert messages[-1][0] == 1.0 and "3/3 full evaluations" in messages[-1][1]
    assert any("ETA" in m for _, m in messages)
    assert row["simulation"] == {"revolutions": 2, "time_step_deg": 12.0, "trim_iterations": 0}


@pytest.mark.slow
def test_verify_row_puts_the_full_model_beside_a_fast_path_optimum(level):
    _, field, port = level
    row = optimize_sector(field, port, method="sbo", budget=12, seed=0, include_history=False)
    out = verify_row(field, port, row, SIM)
    assert out["fidelity"] == "fast" and out["model"] == "fast"
    assert out["verified_model"] == "full_interaction" and out["full_evaluations"] == 1
    assert out["reduction_db"] == row["reduction_db"]
    assert np.isfinite(out["verified_reduction_db"])


def test_simulation_settings_errors():
    with pytest.raises(ValueError, match="revolutions"):
        SimulationSettings(revolutions=0)
    with pytest.raises(ValueError, match="trim_iterations"):
        SimulationSettings(trim_iterations=-1)
    with pytest.raises(ValueError, match="time_step_deg"):
        SimulationSettings(time_step_deg=7.0)
    with pytest.raises(ValueError, match="low_fidelity"):
        optimize_sector_full(None, (0, 10), low_fidelity="nope")


@pytest.mark.slow
def test_mfsbo_on_a_dask_cluster_equals_the_local_run(level, tmp_path):
    """Issue 20 part 2: mfsbo's full simulations are tasks of ``studies.executor``; on a real
    Dask cluster (two single-threaded workers, one numba thread each) the row equals the
    in-process run's to the last bit (a task's result does not depend on where it ran), and
    the simulations ran on the workers."""
    from dask_support import DaskCluster

    from studies.executor import make_executor

    _, field, port = level
    kw = dict(full_budget=2, batch_size=2, simulation=SIM, include_history=True)
    timing = {"full_wall_time_s", "elapsed_s"}
    local = optimize_sector_full(field, port, workers=1, **kw)
    with DaskCluster(tmp_path / "dask", n_workers=2) as cluster:
        with make_executor(dask_address=cluster.address) as ex:
            assert ex.kind == "dask" and ex.workers == 2
            remote = optimize_sector_full(field, port, executor=ex, **kw)
            prefixes = ex.client.run_on_scheduler(
                lambda dask_scheduler: list(dask_scheduler.task_prefixes)
            )
    assert "evaluate_task" in prefixes, prefixes  # Dask's key prefix of _evaluate_task
    assert {k: v for k, v in remote.items() if k not in timing} == {
        k: v for k, v in local.items() if k not in timing
    }
