"""``/v1/presets``: the paper's vehicles."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, HTTPException, Path

from engine.presets import PRESETS

from ...schemas import VehicleSpec
from ...schemas.common import ResponseModel

router = APIRouter(prefix="/v1/presets", tags=["presets"])


class PresetSummary(ResponseModel):
    name: str
    n_rotors: int
    mass_kg: float
    n_blades: int
    omega_rad_s: float
    rotor_radius_m: float
    links: dict[str, str]


@router.get("", response_model=list[PresetSummary])
def list_presets() -> list[PresetSummary]:
    """Preset names with their rotor count, mass, blade count, shaft speed and radius."""
    out = []
    for name, make in PRESETS.items():
        v = make()
        out.append(
            PresetSummary(
                name=name,
                n_rotors=v.n_rotors,
                mass_kg=v.mass_kg,
                n_blades=v.n_blades,
                omega_rad_s=v.omega_rad_s,
                rotor_radius_m=v.rotors[0].radius_m,
                links={"self": f"/v1/presets/{name}"},
            )
        )
    return out


@router.get("/{name}", response_model=VehicleSpec, responses={404: {}})
def get_preset(name: Annotated[str, Path(max_length=64)]) -> VehicleSpec:
    """The full vehicle spec of a preset (the fields a custom ``vehicle`` takes)."""
    if name not in PRESETS:
        raise HTTPException(404, f"unknown preset {name!r}; known: {', '.join(PRESETS)}")
    return VehicleSpec.from_engine(PRESETS[name]())
