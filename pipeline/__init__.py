"""lamic: learning to avoid obstacles with minimal intervention control (Duan et al. 2020)."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("lamic")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0+unknown"
