"""The exception every module raises for a bad setting (a leaf module: no imports, usable from the solver core)."""


class ConfigError(ValueError):
    """An invalid config: the message names the key, the value and what is allowed.

    The CLI reports it as ``invalid config`` (exit code 2); any other exception,
    a ``ValueError`` from the numerics included, is a failure with a traceback.
    """
