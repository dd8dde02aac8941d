"""The vehicle's guidance, navigation and control in pure Python.

No I/O here: no serial, sockets, rerun, typer or link imports (tests/gnc_mirror checks).
"""
