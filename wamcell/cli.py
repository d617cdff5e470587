"""The ``wamcell`` command: a thin dispatcher to subcommand modules.

Each subcommand lives in its own module exposing ``main(argv: list[str]) -> int``; this table
names them, so the core package need not import the daemons or emulators (ARCHITECTURE import
rules) -- they are loaded only when their subcommand runs.
"""

from __future__ import annotations

import importlib
import sys

#: subcommand -> (module, one-line help)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "can": ("wamcell.cli_can", "decode and encode WAM puck CAN frames"),
    "repl": ("wamcell.repl", "interactive protocol console for a CAN bus or a Galil"),
    "run": ("daemons.run", "run a scenario on the emulated cell (default: insertion, both stiffness laws)"),
}


def _usage() -> str:
    lines = ["usage: wamcell COMMAND [ARGS...]", "", "commands:"]
    lines += [f"  {name:<6} {text}" for name, (_, text) in SUBCOMMANDS.items()]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help"):
        print(_usage())
        return 0 if args else 2
    name, rest = args[0], args[1:]
    if name not in SUBCOMMANDS:
        print(f"wamcell: unknown command {name!r} (try: {', '.join(SUBCOMMANDS)})", file=sys.stderr)
        return 2
    module = importlib.import_module(SUBCOMMANDS[name][0])
    rc: int = module.main(rest)
    return rc


if __name__ == "__main__":
    raise SystemExit(main())
