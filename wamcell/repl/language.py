"""The REPL's command language: commands as data, one parser, one completer.

A line is split like a shell line (``shlex``, POSIX rules, so ``"a b"`` is one word). The first
word names a command from a :class:`CommandTable`; the table checks the number of arguments
against the command's :class:`Param` list before the handler runs, so handlers only see
well-shaped argument lists. Lines that name no command go to the table's *fallback* (the Galil
console passes them to the controller as DMC text) or fail with :class:`CommandError`.

Completion is pure: :func:`complete` takes the text before the cursor and returns the candidate
words, asking a callback for the words of each parameter *kind* (node ids, property names...).
The prompt_toolkit adapter in :mod:`wamcell.repl.console` only wraps it.
"""

from __future__ import annotations

import shlex
from collections.abc import Awaitable, Callable, Iterable, Sequence
from dataclasses import dataclass, field

from wamcell.errors import WamcellError


class CommandError(WamcellError, ValueError):
    """A command line that cannot run: unknown command, wrong arguments, bad value.

    The message is one line and names the command, e.g. ``get: unknown property 'FOO'``.
    """


Handler = Callable[[list[str]], Awaitable[None]]
Fallback = Callable[[str], Awaitable[None]]
#: kind, words typed so far (command first) -> candidate words for the next parameter
WordSource = Callable[[str, Sequence[str]], Iterable[str]]


@dataclass(frozen=True, slots=True)
class Param:
    """One positional parameter of a command.

    ``kind`` selects completion words (``"node"``, ``"prop"``, ``"choice"``, ``"text"``...);
    ``choices`` are the words of a ``"choice"`` parameter; ``optional`` parameters may be
    left off the end; a ``repeat`` parameter (last only) takes any number of words (at least
    one unless also ``optional``).
    """

    name: str
    kind: str = "text"
    optional: bool = False
    repeat: bool = False
    choices: tuple[str, ...] = ()

    def usage(self) -> str:
        text = self.name + (" ..." if self.repeat else "")
        return f"[{text}]" if self.optional else text


@dataclass(frozen=True, slots=True)
class Command:
    """A named command: its parameters, a one-line help text and its async handler."""

    name: str
    params: tuple[Param, ...]
    help: str
    handler: Handler
    aliases: tuple[str, ...] = ()

    def usage(self) -> str:
        return " ".join([self.name, *(p.usage() for p in self.params)])

    def check_arity(self, args: Sequence[str]) -> None:
        """Raise :class:`CommandError` with the usage line unless ``args`` fit the params
        (their number, and the words of ``choices`` parameters, case-insensitively)."""
        required = sum(1 for p in self.params if not p.optional)
        unbounded = bool(self.params) and self.params[-1].repeat
        if len(args) < required or (not unbounded and len(args) > len(self.params)):
            raise CommandError(f"{self.name}: expected {self.usage()!r}, got {len(args)} argument(s)")
        for i, arg in enumerate(args):
            param = self.param_at(i)
            if param is not None and param.choices and arg.lower() not in param.choices:
                words = ", ".join(param.choices)
                raise CommandError(f"{self.name}: {param.name} is one of {words}; got {arg!r}")

    def param_at(self, index: int) -> Param | None:
        """The parameter that the ``index``-th argument (0-based) fills, if any."""
        if index < len(self.params):
            return self.params[index]
        if self.params and self.params[-1].repeat:
            return self.params[-1]
        return None


def split_line(line: str) -> list[str]:
    """Split one command line into words; raises :class:`CommandError` on unbalanced quotes."""
    try:
        return shlex.split(line, comments=False, posix=True)
    except ValueError as exc:
        raise CommandError(f"cannot parse {line.strip()!r}: {exc}") from None


def is_comment(line: str) -> bool:
    """Blank lines and lines whose first non-blank character is ``#`` do nothing.

    Only a *leading* ``#`` starts a comment, since ``raw 404#30`` uses ``#`` inside a word.
    """
    text = line.strip()
    return not text or text.startswith("#")


@dataclass
class CommandTable:
    """The commands of one session, looked up by name or alias."""

    commands: list[Command] = field(default_factory=list)
    fallback: Fallback | None = None
    #: one line telling what the fallback does, for ``help``
    fallback_help: str = ""
    #: more first words to complete (the fallback's vocabulary, e.g. DMC mnemonics)
    fallback_words: tuple[str, ...] = ()

    def add(self, command: Command) -> None:
        names = {command.name, *command.aliases}
        taken = names & set(self.names())
        if taken:
            raise ValueError(f"command name(s) {sorted(taken)} defined twice")
        self.commands.append(command)

    def names(self) -> list[str]:
        return [n for c in self.commands for n in (c.name, *c.aliases)]

    def lookup(self, name: str) -> Command | None:
        for command in self.commands:
            if name == command.name or name in command.aliases:
                return command
        return None

    async def execute(self, line: str) -> None:
        """Run one line. Raises :class:`CommandError` (or the handler's own WamcellError)."""
        if is_comment(line):
            return
        first = line.split(maxsplit=1)[0]
        command = self.lookup(first)
        if command is None:
            # the fallback gets the text untouched: DMC has its own quoting and ' comments
            if self.fallback is not None:
                await self.fallback(line.strip())
                return
            raise CommandError(f"unknown command {first!r} (type 'help')")
        args = split_line(line)[1:]
        command.check_arity(args)
        await command.handler(args)

    def help_text(self, name: str | None = None) -> str:
        """``help`` output: every command's usage and help, or one command's."""
        if name is not None:
            command = self.lookup(name)
            if command is None:
                raise CommandError(f"help: no command {name!r}")
            alias = f"  (also: {', '.join(command.aliases)})" if command.aliases else ""
            return f"{command.usage()}\n    {command.help}{alias}"
        width = max(len(c.usage()) for c in self.commands)
        lines = [f"{c.usage():<{width}}  {c.help}" for c in self.commands]
        if self.fallback_help:
            lines.append(self.fallback_help)
        return "\n".join(lines)


def complete(table: CommandTable, before_cursor: str, words_for: WordSource) -> list[str]:
    """Candidate words for the word being typed at the end of ``before_cursor``.

    The first word completes to command names; later words to the words of the parameter
    they fill (``words_for(kind, words_so_far)``, or the param's ``choices``). Candidates are
    filtered by the typed prefix, case-insensitively, and keep their own case.
    """
    try:
        words = shlex.split(before_cursor, posix=True)
    except ValueError:
        return []
    typing_a_word = bool(before_cursor) and not before_cursor[-1].isspace() and bool(words)
    prefix = words.pop() if typing_a_word else ""
    if not words:
        return _matching([*table.names(), *table.fallback_words], prefix)
    command = table.lookup(words[0])
    if command is None:
        return []
    param = command.param_at(len(words) - 1)
    if param is None:
        return []
    pool = param.choices if param.choices else tuple(words_for(param.kind, words))
    return _matching(pool, prefix)


def _matching(pool: Iterable[str], prefix: str) -> list[str]:
    low = prefix.lower()
    seen: dict[str, None] = {}
    for word in pool:
        if word.lower().startswith(low):
            seen.setdefault(word, None)
    return sorted(seen)
