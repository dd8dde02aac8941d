"""vtvl ground station, GNC mirror and simulator for TVC VTVL vehicles."""

__version__ = "0.1.0"
