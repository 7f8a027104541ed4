"""OpenAPI examples for every request body."""

MINIMAL_OPTIMIZATION = {
    "vehicle": {"preset": "quadrotor"},
    "flight": {"mode": "hover"},
    "target": {"sector": {"az_min_deg": -20, "az_max_deg": 20}},
    "optimizer": {"method": "sbo", "budget": 40, "seed": 0},
    "model": "analytic",
}

OPTIMIZATION = {
    "minimal": {
        "summary": "Quadrotor hover, front sector (paper defaults)",
        "value": MINIMAL_OPTIMIZATION,
    },
    "level_port": {
        "summary": "Hexarotor in level flight, the paper's port sector",
        "value": {
            "vehicle": {"preset": "hexarotor"},
            "flight": {"mode": "level", "airspeed_m_s": 28.33},
            "observers": {"plane": {"spacing_m": 10}},
            "target": {"named": "port"},
            "optimizer": {
                "method": "sbo",
                "budget": 100,
                "seed": 1,
                "max_increase_elsewhere_db": 3,
            },
            "model": "fast",
            "n_harmonics": 10,
        },
    },
}

VERIFICATION = {
    "default": {"summary": "Verify the optimised phases", "value": {}},
    "phases": {
        "summary": "Verify a given phase vector (quadrotor: 4 rotors)",
        "value": {"phases_deg": [0, 90, 0, -45], "model": "full_interaction"},
    },
}

SWEEP_BODY = {
    "name": "paper hover table",
    "vehicles": [{"preset": "quadrotor"}, {"preset": "hexarotor"}],
    "flights": [{"mode": "hover"}],
    "sector_set": "paper",
    "optimizer": {"method": "sbo", "budget": 40, "seed": 0},
    "model": "analytic",
}

SWEEP = {
    "paper_hover": {
        "summary": "The paper's Table 4 (two vehicles, nine hover sectors)",
        "value": SWEEP_BODY,
    },
    "sectors": {
        "summary": "One vehicle, two flights, explicit sectors",
        "value": {
            "vehicles": [{"preset": "quadrotor"}],
            "flights": [{"mode": "hover"}, {"mode": "level"}],
            "targets": [{"named": "front"}, {"sector": {"az_min_deg": 70, "az_max_deg": 110}}],
            "optimizer": {"budget": 40},
        },
    },
}

SCHEDULE = {
    "nightly": {
        "summary": "Every night at 02:00 UTC",
        "value": {"name": "nightly hover table", "cron": "0 2 * * *", "sweep": SWEEP_BODY},
    },
}

SCHEDULE_PATCH = {
    "disable": {"summary": "Pause a schedule", "value": {"enabled": False}},
    "retime": {"summary": "Move it to 03:30 UTC", "value": {"cron": "30 3 * * *"}},
}
