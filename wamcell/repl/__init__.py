"""``wamcell repl URL``: an interactive protocol console for a WAM CAN bus or a Galil.

Modules: :mod:`~wamcell.repl.language` (commands as data, parsing, completion),
:mod:`~wamcell.repl.shell` (runs lines, reports errors), :mod:`~wamcell.repl.console`
(prompt_toolkit console and ``--script`` runner).
"""
