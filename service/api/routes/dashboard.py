"""``GET /``: the dashboard, one HTML page whose script talks to the public ``/v1`` API.

The page is rendered here with what it needs at first paint (the presets, the paper's named
sectors, whether API keys are on); its assets are files of the package
(``service/api/static``), so it works with no internet access.
"""

from __future__ import annotations

import html
import json
from importlib import resources

from fastapi import APIRouter, Request
from fastapi.responses import HTMLResponse, RedirectResponse

from engine import __version__ as engine_version
from studies.paper import NAMED_SECTORS, named_sector_deg

from ...schemas.vehicle import preset_n_rotors
from ..middleware import DASHBOARD_CSP

router = APIRouter(include_in_schema=False)


def _presets() -> list[str]:
    from engine.presets import PRESETS

    return sorted(PRESETS)


@router.get("/", response_class=HTMLResponse)
def dashboard(request: Request) -> HTMLResponse:
    settings = request.app.state.settings
    boot = {
        "auth": bool(settings.api_key_list),
        "presets": {name: preset_n_rotors(name) for name in _presets()},
        "named_sectors": {k: list(named_sector_deg(k)) for k in NAMED_SECTORS},
        "version": engine_version,
    }
    page = resources.files("service.api").joinpath("static/index.html").read_text("utf-8")
    page = page.replace(
        "{{BOOT}}", html.escape(json.dumps(boot, separators=(",", ":")), quote=True)
    ).replace("{{VERSION}}", html.escape(engine_version))
    return HTMLResponse(
        page, headers={"Cache-Control": "no-cache", "Content-Security-Policy": DASHBOARD_CSP}
    )


@router.get("/dashboard")
def dashboard_alias() -> RedirectResponse:
    return RedirectResponse("/", status_code=308)
