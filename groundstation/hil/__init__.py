"""Real flight software flown by the simulator over MAVLink HIL: the host SITL build
(:mod:`.sitl`), a board over USB serial (``vtvl hil``), the lockstep bridge
(:mod:`.bridge`), the firmware build (:mod:`.firmware`)."""
