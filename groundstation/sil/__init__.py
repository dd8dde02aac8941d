"""The SIL vehicle: the simulator flown by the GNC mirror, exposed as a MAVLink vehicle.

``sim/`` knows physics and sensors, ``gnc_mirror/`` the flight software, ``link/`` MAVLink;
this package is the small adapter between them that speaks the dialect's vehicle side
exactly as the firmware does (heartbeat, telemetry rates, parameter protocol, commands
with COMMAND_ACK, STATUSTEXT, TIMESYNC, signing).
"""
