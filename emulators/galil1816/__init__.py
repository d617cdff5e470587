"""The emulated Galil DMC-1816 and its rail (see README.md beside this file).

Modules, bottom up: :mod:`.geometry` (track layout), :mod:`.sled` (the stand-in RailAxis),
:mod:`.profiler` and :mod:`.motions` (reference generation), :mod:`.axis` (servo, switches,
supervision), :mod:`.interpreter` (commands -> replies), :mod:`.device` (time, faults, the
in-process control API), :mod:`.transport` (ByteStream, TCP, pty), :mod:`.control` (the
line-based control port), :mod:`.config` (TOML), ``__main__`` (``wamcell-galil-emu``).
"""
