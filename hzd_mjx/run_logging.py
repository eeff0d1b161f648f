"""Moved to `hzd_mjx.runs.records`; this name stays until its last importers move."""

from hzd_mjx.runs.records import (  # noqa: F401
    MetricsWriter,
    format_progress,
    meets_tracking,
    read_metrics,
)
