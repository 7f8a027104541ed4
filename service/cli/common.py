"""Argument helpers shared by the sub-commands (parsing at the edge: degrees in, radians out)."""

from __future__ import annotations

import json
import math

import numpy as np

from . import CliError


def parse_phases_deg(text: str, n_rotors: int) -> np.ndarray:
    """'0,90,0,90' -> radians; one value per rotor, finite."""
    try:
        values = [float(v) for v in text.split(",") if v.strip() != ""]
    except ValueError:
        raise CliError(f"--phases must be comma-separated numbers in degrees, got {text!r}")
    if len(values) != n_rotors:
        raise CliError(f"--phases has {len(values)} values; the vehicle has {n_rotors} rotors")
    if not all(math.isfinite(v) for v in values):
        raise CliError("--phases contains NaN or inf")
    return np.radians(values)


def finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise CliError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise CliError(f"expected a finite number, got {text!r}")
    return value


def write_json(path: str, payload: dict) -> None:
    try:
        with open(path, "w", encoding="utf-8") as fh:
            json.dump(payload, fh, indent=1, allow_nan=False)
            fh.write("\n")
    except OSError as exc:
        raise CliError(f"cannot write {path}: {exc.strerror}") from None


def atmosphere_meta(atm) -> dict:
    return {"altitude_m": atm.altitude_m, "isa_offset_k": atm.isa_offset_k,
            "temperature_k": atm.temperature_k, "pressure_pa": atm.pressure_pa,
            "density_kg_m3": atm.density_kg_m3, "speed_of_sound_m_s": atm.speed_of_sound_m_s}
