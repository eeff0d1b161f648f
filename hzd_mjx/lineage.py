"""Moved to `hzd_mjx.runs.lineage`; this name stays until its last importers move."""

from hzd_mjx.runs.lineage import params_provenance  # noqa: F401
