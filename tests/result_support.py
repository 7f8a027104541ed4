"""The documented keys of the result documents, one list for every test that reads them (the
library's, the CLI's and the API's tests check the same document)."""

#: A sector row's core keys (docs/optimizer.md, "Row keys"): ``optimize_sector``'s row and
#: ``rotorphase optimize --json``.
SECTOR_ROW_KEYS = (
    "az_min_deg",
    "az_max_deg",
    "unsynchronized_mean_db",
    "optimized_mean_db",
    "reduction_db",
    "phases_deg",
    "max_increase_elsewhere_db",
)

#: An optimisation job's result (docs/service.md): the CLI's row keys, the optimiser's history
#: and the run's provenance.
JOB_RESULT_KEYS = (*SECTOR_ROW_KEYS, "history", "engine_version", "request_hash", "field_hash")

#: The keys of a sector of ``verify``'s full-interaction document (docs/interaction.md:
#: ``rotorphase verify --json`` and a verification job's ``full_interaction``), all floats.
VERIFY_SECTOR_KEYS = (
    "az_min_deg",
    "az_max_deg",
    "full_synchronized_mean_db",
    "full_unsynchronized_mean_db",
    "fast_synchronized_mean_db",
    "fast_unsynchronized_mean_db",
)

#: A trim's force and moment residuals (docs/interaction.md, ``trim.residuals``).
TRIM_RESIDUAL_KEYS = {"fx_n", "fy_n", "fz_n", "mx_nm", "my_nm", "mz_nm"}
