"""Processor-in-the-loop: the firmware core on an emulated Cortex-M7 (QEMU ``mps2-an500``)
flown by the simulator over the same HIL bridge as the SITL (:mod:`groundstation.hil`):
the image build (:mod:`.image`), the QEMU process and its UART link (:mod:`.qemu`), the
fast-loop instruction meter (:mod:`.loop_cost`) and the runner (:mod:`.runner`)."""
