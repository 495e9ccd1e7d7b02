"""The exception every module raises for a bad setting (a leaf module: no imports, usable from the solver core)."""


class ConfigError(ValueError):
    """An invalid config: the message names the key, the value and what is allowed.

    The CLI reports it as ``invalid config`` (exit code 2); any other exception,
    a ``ValueError`` from the numerics included, is a failure with a traceback.
    """


class StartInterrupted(Exception):
    """A SIGINT/SIGTERM stopped the start's static relaxation; its state is saved in ``path`` and the same run
    started again goes on from it (torchfrac.start_file). The CLI exits with 130 / 143 as for a stopped run."""

    def __init__(self, signal_name: str, path: object):
        self.signal_name, self.path = signal_name, path
        where = getattr(path, "parent", path)
        super().__init__(f"{signal_name} during the start's static relaxation: its state is saved in {path}; the "
                         f"same run writing to the same directory (hydra.run.dir={where}, or an output.path there) "
                         "goes on from it")
