"""Time, behind one interface (ARCHITECTURE "Time").

Two clocks share the :class:`Clock` protocol -- ``now()`` in seconds and
``await sleep_until(t)``:

* :class:`RealClock` -- monotonic wall time for daemons and live emulators. It sleeps with
  asyncio to just before the deadline, then spins the last ``spin_s`` seconds, because plain
  ``asyncio.sleep`` wakes up to ~1 ms late (epoll granularity, see ARCHITECTURE "Timing").
  It re-checks the deadline after waking (uvloop timers can fire early).
* :class:`SimClock` -- simulated time for the deterministic runner. It runs on a
  :class:`SimEventLoop`, whose time only moves when every task is waiting: the loop's
  selector, instead of blocking for ``timeout`` seconds, advances virtual time by exactly that
  amount. Runs are therefore bit-for-bit repeatable and faster than real time.

Use :func:`run_sim` to run a coroutine on simulated time::

    result = run_sim(main(SimClock()))

A periodic loop -- do some work, sleep until the time it names, again -- is one call on any
clock: :func:`every` (on simulated time as loop callbacks, :func:`sleep_between`; on any other
clock the plain sleeping loop), so no device picks its path by the clock's type.

Inside a :class:`SimEventLoop`, ``asyncio.sleep``, ``asyncio.wait_for`` timeouts and
``loop.call_later`` all use virtual time too, so ordinary asyncio code works unchanged.
Real I/O (sockets, threads calling ``call_soon_threadsafe``) still works, but makes a run
non-deterministic; the deterministic runner uses only in-memory links.
"""

from __future__ import annotations

import asyncio
import contextlib
import ctypes
import os
import selectors
import sys
import time
from collections.abc import Callable, Coroutine, Mapping
from threading import get_ident
from typing import Any, Protocol, TypeVar, runtime_checkable

T = TypeVar("T")

#: Default final busy-wait before a real-time deadline, s (ARCHITECTURE "Timing").
DEFAULT_SPIN_S = 0.0003
#: a simulated-time loop with callbacks ready polls real I/O on every this many turns
POLL_EVERY = 64


@runtime_checkable
class Clock(Protocol):
    """A source of time: seconds as float, monotonic, origin arbitrary."""

    def now(self) -> float:
        """Current time, s."""
        ...

    async def sleep_until(self, t: float) -> None:
        """Return at (or as soon as possible after) time ``t``; return at once if it passed."""
        ...


class _TimerFd:
    """A Linux ``timerfd`` on CLOCK_MONOTONIC (``time.monotonic``'s clock) watched by the event
    loop: a wake-up at an absolute time with microsecond resolution, where the loop's own timers
    wait whole milliseconds (epoll's timeout is in ms, rounded up; libuv's timers too). Python
    3.11 has no ``os.timerfd_*``, so libc is called through ctypes."""

    CLOCK_MONOTONIC = 1
    TFD_NONBLOCK, TFD_CLOEXEC, TFD_TIMER_ABSTIME = 0o4000, 0o2000000, 1

    class _Spec(ctypes.Structure):
        _fields_ = [("interval_s", ctypes.c_long), ("interval_ns", ctypes.c_long),
                    ("value_s", ctypes.c_long), ("value_ns", ctypes.c_long)]

    def __init__(self) -> None:
        self._libc = ctypes.CDLL(None, use_errno=True)
        self.fd = int(self._libc.timerfd_create(self.CLOCK_MONOTONIC, self.TFD_NONBLOCK | self.TFD_CLOEXEC))
        if self.fd < 0:
            raise OSError(ctypes.get_errno(), "timerfd_create")
        self._loop: asyncio.AbstractEventLoop | None = None
        self._waiter: asyncio.Future[None] | None = None

    @property
    def busy(self) -> bool:
        return self._waiter is not None

    def _fired(self) -> None:
        try:
            os.read(self.fd, 8)
        except BlockingIOError:  # a readiness seen before the timer was re-armed: not a firing
            return
        w, self._waiter = self._waiter, None
        if w is not None and not w.done():
            w.set_result(None)

    async def wait_until(self, t: float) -> None:
        loop = asyncio.get_running_loop()
        if loop is not self._loop:
            if self._loop is not None and not self._loop.is_closed():
                with contextlib.suppress(Exception):
                    self._loop.remove_reader(self.fd)
            loop.add_reader(self.fd, self._fired)
            self._loop = loop
        sec = int(t)
        spec = self._Spec(0, 0, sec, max(1, int((t - sec) * 1e9)))
        if self._libc.timerfd_settime(self.fd, self.TFD_TIMER_ABSTIME, ctypes.byref(spec), None) < 0:
            raise OSError(ctypes.get_errno(), "timerfd_settime")
        fut = self._waiter = loop.create_future()
        try:
            await fut
        finally:
            if self._waiter is fut:  # fired: _fired cleared it, and the next waiter may be set
                self._waiter = None

    def close(self) -> None:
        if self._loop is not None and not self._loop.is_closed():
            with contextlib.suppress(Exception):
                self._loop.remove_reader(self.fd)
        with contextlib.suppress(OSError):
            os.close(self.fd)


class RealClock:
    """Monotonic wall-clock time (``time.monotonic``).

    ``spin_s`` is the final busy-wait before a deadline: the coarse part of the wait goes to
    the event loop, the last ``spin_s`` seconds spin (``time.sleep(0)`` yields the GIL).
    Set ``spin_s=0`` to never spin (lower CPU, ~1 ms lateness with the default loop).

    ``precise=True`` (Linux): the wait goes to a ``timerfd`` (:class:`_TimerFd`) instead of a
    loop timer, so a release point is met within tens of microseconds without spinning; one
    task at a time uses it (the control loop's), any other waits on the loop's timers.
    Elsewhere it is ignored.
    """

    def __init__(self, spin_s: float = DEFAULT_SPIN_S, *, precise: bool = False) -> None:
        if spin_s < 0:
            raise ValueError(f"spin_s must be >= 0, got {spin_s}")
        self.spin_s = spin_s
        self._tfd: _TimerFd | None = None
        if precise and sys.platform.startswith("linux"):
            with contextlib.suppress(OSError, AttributeError):
                self._tfd = _TimerFd()

    @property
    def precise(self) -> bool:
        """Whether waits go to a timerfd."""
        return self._tfd is not None

    def now(self) -> float:
        return time.monotonic()

    async def sleep_until(self, t: float) -> None:
        tfd = self._tfd
        if tfd is not None and not tfd.busy and t - self.spin_s > time.monotonic():
            await tfd.wait_until(t - self.spin_s)
        # Coarse sleep; loop because timers may fire early (seen with uvloop).
        while True:
            remaining = t - time.monotonic() - self.spin_s
            if remaining <= 0:
                break
            await asyncio.sleep(remaining)
        while time.monotonic() < t:
            time.sleep(0)
        # Always give other tasks one turn, even if the deadline has already passed, so a
        # late loop cannot starve the rest of the program.
        await asyncio.sleep(0)


class LoopTime:
    """``asyncio.get_running_loop().time()`` as a callable, with the loop looked up once.

    The lookup costs ~0.5 µs and the sim reads the time on every frame and substep. A cached
    loop is still this thread's running loop exactly while its ``_thread_id`` is this
    thread's (asyncio sets it for the run and clears it after, and runs one loop per thread
    at a time), so the answer is the same number; another loop, or none running (the
    ``RuntimeError``), goes back to the lookup. Loops without ``_thread_id`` are not cached.
    """

    __slots__ = ("_loop",)

    def __init__(self) -> None:
        self._loop: asyncio.AbstractEventLoop | None = None

    def __call__(self) -> float:
        loop = self._loop
        if loop is None or loop._thread_id != get_ident():  # type: ignore[attr-defined]
            loop = asyncio.get_running_loop()
            self._loop = loop if isinstance(loop, asyncio.BaseEventLoop) else None
        return loop.time()


class SimClock:
    """Simulated time: the running loop's virtual time (needs a :class:`SimEventLoop`)."""

    def __init__(self) -> None:
        self._time = LoopTime()

    def now(self) -> float:
        """``asyncio.get_running_loop().time()``, s (the loop looked up once: :class:`LoopTime`)."""
        return self._time()

    async def sleep_until(self, t: float) -> None:
        loop = asyncio.get_running_loop()
        if not isinstance(loop, SimEventLoop):
            raise RuntimeError("SimClock needs a SimEventLoop (use wamcell.clock.run_sim)")
        delay = t - loop.time()
        await asyncio.sleep(delay if delay > 0 else 0)


class _VirtualSelector(selectors.BaseSelector):
    """A selector that never blocks: it advances the loop's virtual time instead.

    Registered file objects (the loop's self-pipe, any real socket) are polled without
    waiting; if nothing is ready and the loop wants to wait ``timeout`` seconds, virtual time
    jumps forward by ``timeout``. With no timer pending (``timeout is None``) and nothing
    ready, it blocks on real I/O -- the only way anything can happen then.
    """

    def __init__(self, loop: SimEventLoop) -> None:
        self._real = selectors.DefaultSelector()
        self._loop = loop
        self._turns = 0

    def register(
        self, fileobj: Any, events: int, data: Any = None
    ) -> selectors.SelectorKey:
        return self._real.register(fileobj, events, data)

    def unregister(self, fileobj: Any) -> selectors.SelectorKey:
        return self._real.unregister(fileobj)

    def modify(self, fileobj: Any, events: int, data: Any = None) -> selectors.SelectorKey:
        return self._real.modify(fileobj, events, data)

    def select(
        self, timeout: float | None = None
    ) -> list[tuple[selectors.SelectorKey, int]]:
        if timeout == 0:
            # callbacks are ready: the loop only polls. Real I/O (none in a deterministic run)
            # is polled before virtual time moves and every POLL_EVERY-th turn, not on each
            # of the many turns of a simulated cycle (a syscall each).
            self._turns += 1
            if self._turns % POLL_EVERY:
                return []
        ready = self._real.select(0)
        if ready:
            return ready
        if timeout is None:
            return self._real.select(None)
        if timeout > 0:
            self._loop.advance(timeout)
        return []

    def close(self) -> None:
        self._real.close()

    def get_map(self) -> Mapping[Any, selectors.SelectorKey]:
        return self._real.get_map()


class SimEventLoop(asyncio.SelectorEventLoop):
    """An asyncio loop on virtual time that starts at ``start`` seconds."""

    def __init__(self, start: float = 0.0) -> None:
        self._virtual_time = float(start)
        super().__init__(selector=_VirtualSelector(self))
        # Timers due within this much of "now" fire together; keep it tiny so ordering of
        # events microseconds apart is preserved exactly.
        self._clock_resolution = 1e-9

    def time(self) -> float:
        return self._virtual_time

    def advance(self, dt: float) -> None:
        """Move virtual time forward by ``dt`` seconds (never backward)."""
        if dt > 0:
            self._virtual_time += dt


async def sleep_between(step: Callable[[], float | None], first: float) -> None:
    """Run ``step`` at ``first`` (s, the running loop's time) and then at each time it returns,
    as a task would that slept until each with :meth:`SimClock.sleep_until`; return once it
    returns None. Needs a :class:`SimEventLoop` (:func:`every` checks).

    A task that does some work, then ``await SimClock.sleep_until(t)``, costs per wake-up a
    future, a timer, the future's callback waking the task one turn of the loop later, a task
    step and the sleep's coroutines. This keeps exactly the loop's side of that -- the timer at
    the same time (``call_later(t - now)``, what ``asyncio.sleep`` schedules; ``call_soon``
    where the time has come, as ``sleep(0)`` yields), and the work one turn after the timer
    fires, where the woken task ran -- so everything else on the loop sees the same events in
    the same order (and a deterministic run stays the same run), without the task's machinery
    per wake-up.

    Cancelling the awaiting task stops it at once: a step that was due runs no more. An
    exception from ``step`` ends it and is raised here, as from the task's loop.
    """
    loop = asyncio.get_running_loop()
    ended: asyncio.Future[None] = loop.create_future()
    handle: asyncio.Handle | None = None

    def due() -> None:  # the timer fired: the sleeping task would run one turn later
        nonlocal handle
        handle = loop.call_soon(turn)

    def turn() -> None:
        if not ended.done():
            try:
                t = step()
            except Exception as exc:
                ended.set_exception(exc)
                return
            if t is None:
                ended.set_result(None)
            else:
                wake(t)

    def wake(t: float) -> None:  # SimClock.sleep_until(t): asyncio.sleep(t - now, or 0)
        nonlocal handle
        delay = t - loop.time()
        handle = loop.call_later(delay, due) if delay > 0 else loop.call_soon(turn)

    wake(first)
    try:
        await ended
    finally:
        if handle is not None:
            handle.cancel()


async def every(clock: Clock, step: Callable[[], float | None], first: float) -> None:
    """Run ``step`` at ``first`` (s, on ``clock``) and then at each time it returns, until it
    returns None -- a device's periodic loop (a servo sample, a hold, a watch) on any clock.

    The same as ``t = first; while t is not None: await clock.sleep_until(t); t = step()``.
    On a :class:`SimClock` under a :class:`SimEventLoop` it runs as loop callbacks
    (:func:`sleep_between`: the same timers and turns as that loop, so the same run, without
    a task's wake-up per step); on every other clock it is that loop.
    """
    if isinstance(clock, SimClock) and isinstance(asyncio.get_running_loop(), SimEventLoop):
        await sleep_between(step, first)
        return
    t: float | None = first
    while t is not None:
        await clock.sleep_until(t)
        t = step()


def run_sim(coro: Coroutine[Any, Any, T], *, start: float = 0.0) -> T:
    """Run ``coro`` to completion on a fresh :class:`SimEventLoop`; return its result."""
    loop = SimEventLoop(start)
    try:
        asyncio.set_event_loop(loop)
        return loop.run_until_complete(coro)
    finally:
        try:
            _cancel_all(loop)
            loop.run_until_complete(loop.shutdown_asyncgens())
        finally:
            asyncio.set_event_loop(None)
            loop.close()


def _cancel_all(loop: asyncio.AbstractEventLoop) -> None:
    tasks = [t for t in asyncio.all_tasks(loop) if not t.done()]
    for t in tasks:
        t.cancel()
    if tasks:
        loop.run_until_complete(asyncio.gather(*tasks, return_exceptions=True))
