"""vtvl ground station, GNC mirror and simulator for TVC VTVL vehicles."""

from . import native as _native

__version__ = "0.1.0"

# the compiled hot loop when built and current, else the same code as pure Python
_native.select()
