"""The error every run file (checkpoint, parameter file) raises when it cannot be used."""


class CheckpointError(ValueError):
    """A missing, corrupt, incompatible or mismatching checkpoint or parameter file."""
