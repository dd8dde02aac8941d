"""Tuning: step tests on a connected vehicle, parameter files against a vehicle, and
automated gain tuning on the simulator (the paper's "future work": automated PID tuning)."""
