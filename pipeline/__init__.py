"""lamic: learning to avoid obstacles with minimal intervention control (Duan et al. 2020)."""


def __getattr__(name: str):
    # ``__version__`` is looked up on first use: importlib.metadata costs ~15 ms, which
    # `lamic --help` need not pay (issue 13, a fast start).
    if name == "__version__":
        from importlib.metadata import PackageNotFoundError, version

        try:
            value = version("lamic")
        except PackageNotFoundError:  # running from a source tree that was never installed
            value = "0+unknown"
        globals()["__version__"] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
