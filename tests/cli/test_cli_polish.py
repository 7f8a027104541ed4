"""CLI and packaging polish: --version, output paths checked before computing, --png-dir
created, ``db current`` creates nothing, no crash without a writable HOME, and a wheel
installed outside the repository migrates and serves."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cli import main

REPO = Path(__file__).resolve().parents[2]
PY = sys.executable


def test_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    out = capsys.readouterr().out.strip()
    assert out.startswith("rotorphase ") and "engine" in out


@pytest.mark.parametrize(
    "argv",
    [
        ["footprint", "--phases", "0,90,0,90", "--png", "/nonexistent/x.png"],
        ["footprint", "--unsynchronized", "--json", "/nonexistent/x.json"],
        ["footprint", "--unsynchronized", "--csv", "/nonexistent/x.csv"],
        ["footprint", "--unsynchronized", "--netcdf", "/nonexistent/x.nc"],
        ["optimize", "--png", "/nonexistent/o.png"],
        ["optimize", "--json", "/nonexistent/o.json"],
        ["optimize", "--convergence-png", "/nonexistent/c.png"],
        ["optimize", "--history-csv", "/nonexistent/h.csv"],
        ["sweep", "--json", "/nonexistent/s.json"],
        ["sweep", "--csv", "/nonexistent/s.csv"],
        ["trim", "--json", "/nonexistent/t.json"],
        ["verify", "--phases", "0,0,0,0", "--png", "/nonexistent/v.png"],
        ["verify", "--phases", "0,0,0,0", "--json", "/nonexistent/v.json"],
    ],
)
def test_unwritable_output_paths_exit_2_before_computing(argv, capsys):
    t0 = time.perf_counter()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "/nonexistent" in err and "does not exist" in err, err
    assert "computing" not in err and "Traceback" not in err
    assert time.perf_counter() - t0 < 2.0  # nothing was computed


@pytest.mark.slow
def test_sweep_png_dir_is_created(tmp_path):
    d = tmp_path / "new" / "pngs"
    argv = ["sweep", "--method", "random", "--budget", "2", "--grid-spacing", "10"]
    argv += ["--harmonics", "2", "--model", "analytic", "--png-dir", str(d)]
    assert main(argv) == 0
    assert len(list(d.glob("*.png"))) == 9


def _env(**extra) -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith("ROTORPHASE_")}
    env.update(extra)
    return env


def test_db_current_does_not_create_a_database(tmp_path):
    db = tmp_path / "sub" / "r.db"
    r = subprocess.run(
        [PY, "-m", "cli", "db", "current"],
        env=_env(ROTORPHASE_DATABASE_URL=f"sqlite:///{db}", PYTHONPATH=str(REPO)),
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert "current: base" in r.stdout and "head: " in r.stdout
    assert not db.exists() and not db.parent.exists()


def test_no_writable_home_or_package_directory_does_not_crash_at_import(tmp_path):
    """numba's ``cache=True`` needs a writable cache: with neither HOME nor the package's
    ``__pycache__`` writable, the commands still run."""
    root = tmp_path / "pkg"
    for name in ("engine", "optimizer", "studies", "cli", "service"):
        shutil.copytree(REPO / name, root / name, ignore=shutil.ignore_patterns("__pycache__"))
    (root / "engine" / "interaction" / "__pycache__").write_text("")  # mkdir there fails
    env = _env(HOME="/dev/null", XDG_CACHE_HOME="/dev/null/cache", PYTHONPATH=str(root))
    env.pop("NUMBA_CACHE_DIR", None)
    code = "import cli, engine.interaction.biot_savart as b; print(b.HAVE_NUMBA)"
    r = subprocess.run(
        [PY, "-c", code], env=env, cwd=root, capture_output=True, text=True, timeout=300
    )
    assert r.returncode == 0, r.stderr[-2000:]
    r = subprocess.run(
        [PY, "-m", "cli", "presets"], env=env, cwd=root, capture_output=True, text=True, timeout=300
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert "quadrotor" in r.stdout


@pytest.mark.slow
def test_a_wheel_installed_outside_the_repository_migrates_and_serves(tmp_path):
    """Build the wheel, install it (with the dependencies of this environment) into a fresh
    virtual environment, and from a directory outside the repository run ``db upgrade``,
    ``db current`` and ``serve`` until /readyz answers."""
    wheels = tmp_path / "wheels"
    src = tmp_path / "src"  # a clean copy: an in-tree build/ would leak stale files
    for name in ("engine", "optimizer", "studies", "cli", "service", "migrations"):
        shutil.copytree(REPO / name, src / name, ignore=shutil.ignore_patterns("__pycache__"))
    for name in ("pyproject.toml", "setup.py", "README.md"):
        shutil.copy(REPO / name, src / name)
    r = subprocess.run(
        [PY, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(wheels), str(src)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    (wheel,) = wheels.glob("rotorphase-*.whl")
    venv = tmp_path / "venv"
    subprocess.run([PY, "-m", "venv", "--without-pip", str(venv)], check=True)
    vpy = venv / "bin" / "python"
    # this environment's site-packages provide the dependencies; the project is the wheel
    site = subprocess.run(
        [PY, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    vsite = subprocess.run(
        [str(vpy), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    Path(vsite, "deps.pth").write_text(site + "\n")
    r = subprocess.run(
        [PY, "-m", "pip", "--python", str(vpy), "install", "--no-deps", "--no-index", str(wheel)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    work = tmp_path / "elsewhere"
    work.mkdir()
    rp = venv / "bin" / "rotorphase"
    env = _env(ROTORPHASE_DATABASE_URL=f"sqlite:///{work / 'r.db'}")
    env.pop("PYTHONPATH", None)
    check = subprocess.run(
        [str(vpy), "-c", "import service, sys; print(service.__file__)"],
        env=env,
        cwd=work,
        capture_output=True,
        text=True,
    )
    assert str(REPO) not in check.stdout and str(venv) in check.stdout, check.stdout
    for args in (["db", "upgrade"], ["db", "current"]):
        r = subprocess.run(
            [str(rp), *args], env=env, cwd=work, capture_output=True, text=True, timeout=300
        )
        assert r.returncode == 0, r.stderr[-3000:]
    assert "(at head)" in r.stdout
    import httpx
    from service_support import free_port, stop, wait_http

    port = free_port()
    proc = subprocess.Popen(
        [str(rp), "serve", "--port", str(port), "--no-scheduler", "--log-level", "warning"],
        env=env,
        cwd=work,
    )
    try:
        wait_http(f"http://127.0.0.1:{port}/healthz", proc, 120)
        r = httpx.get(f"http://127.0.0.1:{port}/readyz", timeout=10)
        assert r.json()["checks"]["migrations"]["ok"], r.text
    finally:
        assert stop(proc) == 0
