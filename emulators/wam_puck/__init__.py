"""The WAM puck emulator: one Barrett WAM's CAN bus, the device role of the puck codec.

* :class:`emulators.wam_puck.bus.WamBusEmulator` -- pucks 1-7, safety 10, optional F/T 8 and
  hand 11-14 on any ``CanLink`` and ``Clock``; run-time control: ``press``, ``set_pendant``,
  ``inject``, ``clear_faults``, ``state``;
* :mod:`emulators.wam_puck.config` -- ``BusConfig``/``EmulatorConfig``/``FaultConfig``;
* :mod:`emulators.wam_puck.control` -- the same control as JSON lines over loopback TCP;
* ``python -m emulators.wam_puck`` (``wamcell-puck-emu``) -- the program.
"""
