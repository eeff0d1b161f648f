"""Run management: config, presets, recipes, fingerprints, the run loop, records, lineage and
checkpoints of `python -m hzd_mjx.train` (modules import nothing from here)."""
