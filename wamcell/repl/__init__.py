"""``wamcell repl URL``: an interactive protocol console for a WAM CAN bus or a Galil.

Modules: :mod:`~wamcell.repl.app` (command line, ``main``), :mod:`~wamcell.repl.language`
(commands as data, parsing, completion), :mod:`~wamcell.repl.shell` (runs lines, reports
errors), :mod:`~wamcell.repl.console` (prompt_toolkit console, ``--script`` runner),
:mod:`~wamcell.repl.can_session` (the CAN console), :mod:`~wamcell.repl.galil_session` (the
Galil teach pendant), :mod:`~wamcell.repl.control` (emulator control ports),
:mod:`~wamcell.repl.emulate` (``--emulate``: emulators as child processes).
"""

from wamcell.repl.app import main

__all__ = ["main"]
