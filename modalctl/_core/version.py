"""The installed version of modalctl (a layer-free home for ``__version__``)."""

from importlib.metadata import PackageNotFoundError, version as _version

try:
    __version__ = _version("modalctl")
except PackageNotFoundError:  # running from a source tree without install
    __version__ = "0.1.0"
