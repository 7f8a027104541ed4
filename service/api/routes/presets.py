"""``/v1/presets``: the paper's vehicles."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, Path
from typing import Annotated

from engine.presets import PRESETS

from ...schemas import VehicleSpec

router = APIRouter(prefix="/v1/presets", tags=["presets"])


@router.get("")
def list_presets() -> list[dict]:
    """Preset names with their rotor count and mass."""
    out = []
    for name, make in PRESETS.items():
        v = make()
        out.append({"name": name, "n_rotors": v.n_rotors, "mass_kg": v.mass_kg,
                    "n_blades": v.n_blades, "omega_rad_s": v.omega_rad_s,
                    "links": {"self": f"/v1/presets/{name}"}})
    return out


@router.get("/{name}", response_model=VehicleSpec, responses={404: {}})
def get_preset(name: Annotated[str, Path(max_length=64)]) -> VehicleSpec:
    """The full vehicle spec of a preset (the fields a custom ``vehicle`` takes)."""
    if name not in PRESETS:
        raise HTTPException(404, f"unknown preset {name!r}; known: {', '.join(PRESETS)}")
    return VehicleSpec.from_engine(PRESETS[name]())
