"""The installed version of pkm_pin (looked up once)."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("pkm-pin")
except PackageNotFoundError:  # pragma: no cover - running from a source tree without install
    __version__ = "0+unknown"
