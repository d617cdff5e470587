"""The loop-native in-memory CAN bus and byte-stream pair, on real and simulated time."""

from __future__ import annotations

import asyncio

import pytest

from wamcell.clock import SimClock, run_sim
from wamcell.errors import LinkClosed, LinkTimeout
from wamcell.links.base import ByteStream, CanLink
from wamcell.links.memory import MemoryBus, frame_bits, memory_stream_pair
from wamcell.protocols.frame import CanFrame


def f(can_id: int, data: bytes = b"") -> CanFrame:
    return CanFrame(can_id, data)


async def test_every_other_node_receives_every_frame_in_order() -> None:
    bus = MemoryBus()
    a, b, c = bus.attach("a"), bus.attach("b"), bus.attach("c")
    assert isinstance(a, CanLink)
    sent = [f(0x400 + i % 8, bytes([i % 256])) for i in range(300)]
    for i, frame in enumerate(sent):
        await (a if i % 2 else b).send(frame)
    got_c = [await c.recv(timeout=1) for _ in sent]
    assert got_c == sent
    assert [await a.recv(timeout=1) for _ in range(150)] == sent[0::2]  # only b's frames
    assert [await b.recv(timeout=1) for _ in range(150)] == sent[1::2]
    with pytest.raises(LinkTimeout):
        await a.recv(timeout=0)  # never its own frames
    await bus.aclose()


async def test_late_attach_sees_only_later_frames() -> None:
    bus = MemoryBus()
    a, b = bus.attach(), bus.attach()
    await a.send(f(1))
    c = bus.attach()
    await a.send(f(2))
    assert await c.recv(timeout=1) == f(2)
    assert [await b.recv(1), await b.recv(1)] == [f(1), f(2)]
    await bus.aclose()


async def test_recv_waits_for_a_later_send() -> None:
    bus = MemoryBus()
    a, b = bus.attach(), bus.attach()
    waiter = asyncio.create_task(b.recv(timeout=5))
    await asyncio.sleep(0)
    assert not waiter.done()
    await a.send(f(0x123, b"\x01"))
    assert await waiter == f(0x123, b"\x01")
    await bus.aclose()


async def test_close_semantics() -> None:
    bus = MemoryBus()
    a, b = bus.attach("a"), bus.attach("b")
    pending = asyncio.create_task(b.recv())
    await asyncio.sleep(0)
    await b.aclose()
    with pytest.raises(LinkClosed):
        await pending
    with pytest.raises(LinkClosed):
        await b.recv(timeout=1)
    with pytest.raises(LinkClosed):
        await b.send(f(1))
    await a.send(f(2))  # a closed node is detached, the bus carries on
    assert bus.nodes == (a,)
    await a.aclose()


async def test_async_for_ends_at_close() -> None:
    bus = MemoryBus()
    a, b = bus.attach(), bus.attach()
    got: list[CanFrame] = []

    async def reader() -> None:
        async for frame in b:
            got.append(frame)
            if len(got) == 3:
                await b.aclose()

    task = asyncio.create_task(reader())
    for i in range(5):
        await a.send(f(i))
    await asyncio.wait_for(task, 1)
    assert got == [f(0), f(1), f(2)]
    await a.aclose()


async def test_tap_sees_all_traffic_with_sender() -> None:
    bus = MemoryBus()
    a, b = bus.attach("host"), bus.attach("puck")
    seen: list[tuple[str, str]] = []

    def tap(frame: CanFrame, sender: str) -> None:
        seen.append((str(frame), sender))

    bus.add_tap(tap)
    await a.send(f(0x404, b"\x30"))
    await b.send(f(0x423, b"\x80\x00\x00"))
    bus.remove_tap(tap)
    await a.send(f(1))
    assert seen == [("404#30", "host"), ("423#800000", "puck")]
    await bus.aclose()


async def test_taps_added_or_removed_by_a_tap_count_from_the_next_frame() -> None:
    """A delivery hands a frame to the taps there were when it began (the bus keeps them as
    a tuple made on add/remove, as a copy of the list per frame would be)."""
    bus = MemoryBus()
    a, _b = bus.attach("host"), bus.attach("puck")
    seen: list[tuple[str, int]] = []

    def late(frame: CanFrame, sender: str) -> None:
        seen.append(("late", frame.can_id))

    def first(frame: CanFrame, sender: str) -> None:
        seen.append(("first", frame.can_id))
        if frame.can_id == 1:
            bus.add_tap(late)
        if frame.can_id == 2:
            bus.remove_tap(first)
            bus.remove_tap(late)

    def second(frame: CanFrame, sender: str) -> None:
        seen.append(("second", frame.can_id))

    bus.add_tap(first)
    bus.add_tap(second)
    for i in (1, 2, 3):
        await a.send(f(i))
    assert seen == [("first", 1), ("second", 1), ("first", 2), ("second", 2), ("late", 2), ("second", 3)]
    await bus.aclose()


async def test_rx_capacity_drops_oldest_and_counts() -> None:
    bus = MemoryBus(rx_capacity=4)
    a, b = bus.attach(), bus.attach()
    for i in range(10):
        await a.send(f(i))
    assert b.overruns == 6
    assert [await b.recv(1) for _ in range(4)] == [f(6), f(7), f(8), f(9)]
    await bus.aclose()


def test_timestamps_are_simulated_time() -> None:
    async def body() -> list[float]:
        bus = MemoryBus()
        a, b = bus.attach(), bus.attach()
        for _ in range(3):
            await asyncio.sleep(0.5)
            await a.send(f(1))
        stamps = [(await b.recv(1)).timestamp for _ in range(3)]
        await bus.aclose()
        return stamps

    assert run_sim(body()) == [0.5, 1.0, 1.5]


def test_recv_timeout_on_simulated_time() -> None:
    async def body() -> float:
        clock = SimClock()
        bus = MemoryBus()
        b = bus.attach()
        t0 = clock.now()
        with pytest.raises(LinkTimeout):
            await b.recv(timeout=0.25)
        await bus.aclose()
        return clock.now() - t0

    assert run_sim(body()) == 0.25


def test_wire_time_model_and_arbitration() -> None:
    async def body() -> list[tuple[float, int]]:
        bus = MemoryBus(bit_rate=1_000_000)
        host, p1, p2, obs = bus.attach("host"), bus.attach("p1"), bus.attach("p2"), bus.attach("obs")
        # host starts first; while its frame is on the wire, 0x300 and 0x100 queue up.
        sends = [asyncio.create_task(host.send(f(0x404, b"\x30")))]
        await asyncio.sleep(0)
        sends.append(asyncio.create_task(p2.send(f(0x300, bytes(8)))))
        sends.append(asyncio.create_task(p1.send(f(0x100, bytes(6)))))
        await asyncio.gather(*sends)
        out = [(round((fr := await obs.recv(1)).timestamp * 1e6, 6), fr.can_id) for _ in range(3)]
        await bus.aclose()
        return out

    t1 = frame_bits(f(0x404, b"\x30"))
    t2 = t1 + frame_bits(f(0x100, bytes(6)))
    t3 = t2 + frame_bits(f(0x300, bytes(8)))
    assert (t1, frame_bits(f(0, bytes(8)))) == (55, 111)
    assert run_sim(body()) == [(t1, 0x404), (t2, 0x100), (t3, 0x300)]


async def _sim_scenario() -> list[tuple[float, str, str]]:
    """A host polling three pucks every 2 ms; each puck replies after its own latency."""
    bus = MemoryBus(bit_rate=1_000_000)
    host = bus.attach("host")
    trace: list[tuple[float, str, str]] = []
    bus.add_tap(lambda fr, who: trace.append((fr.timestamp, who, str(fr))))

    async def puck(node: int, latency: float) -> None:
        link = bus.attach(f"puck{node}")
        async for frame in link:
            if frame.can_id == 0x404:
                await asyncio.sleep(latency)
                await link.send(f(0x403 | (node << 5), bytes([node, 0, 0])))

    pucks = [asyncio.create_task(puck(n, 30e-6 * n)) for n in (1, 2, 3)]
    await asyncio.sleep(0)
    clock = SimClock()
    for k in range(20):
        await clock.sleep_until(0.002 * (k + 1))
        await host.send(f(0x404, b"\x30"))
        for _ in range(3):
            await host.recv(timeout=0.001)
    await bus.aclose()
    await asyncio.gather(*pucks)
    return trace


def test_simulated_bus_is_deterministic() -> None:
    first = run_sim(_sim_scenario())
    assert len(first) == 20 * 4
    for _ in range(3):
        assert run_sim(_sim_scenario()) == first


# --------------------------------------------------------------------------- streams


async def test_stream_pair_both_ways() -> None:
    a, b = memory_stream_pair()
    assert isinstance(a, ByteStream)
    await a.write(b"TPX\r")
    await a.write(b";")
    assert await b.read(timeout=1) == b"TPX\r;"
    await b.write(b" 0000000012\r\n:")
    assert await a.read(3, timeout=1) == b" 00"
    assert await a.read(timeout=1) == b"00000012\r\n:"
    await a.aclose()
    await b.aclose()


async def test_stream_timeout_and_close() -> None:
    a, b = memory_stream_pair()
    with pytest.raises(LinkTimeout):
        await a.read(timeout=0.01)
    pending = asyncio.create_task(a.read())
    await asyncio.sleep(0)
    await b.write(b"last")
    await b.aclose()
    assert await pending == b"last"  # buffered data is still delivered
    with pytest.raises(LinkClosed):
        await a.read(timeout=1)
    with pytest.raises(LinkClosed):
        await a.write(b"x")  # peer gone
    with pytest.raises(LinkClosed):
        await b.write(b"x")  # self closed
    await a.aclose()
    with pytest.raises(LinkClosed):
        await a.read()


async def test_stream_close_wakes_reader() -> None:
    a, b = memory_stream_pair()
    pending = asyncio.create_task(a.read())
    await asyncio.sleep(0)
    await b.aclose()
    with pytest.raises(LinkClosed):
        await pending
    await a.aclose()


async def test_stream_read_without_a_deadline_is_the_read_with_one() -> None:
    """A read with no timeout skips the timeout context: the same bytes, waits and ends as a
    read with a deadline that never comes (the plain form)."""

    async def script(timeout: float | None) -> list[object]:
        a, b = memory_stream_pair()
        seen: list[object] = []

        async def reader() -> None:
            for n in (1, 4096, 2, 3, 4096, 4096, 4096, 4096, 4096):
                try:
                    seen.append(await a.read(n, timeout=timeout))
                except LinkClosed as exc:
                    seen.append(type(exc))
                    return

        task = asyncio.create_task(reader())
        for chunk in (b"TPX;PA 5\r", b"", b"abc", b"de", b"f"):
            await b.write(chunk)
            await asyncio.sleep(0)
            seen.append(("wrote", chunk))
        await asyncio.sleep(0)
        await b.write(b"last")
        await b.aclose()
        await task
        with pytest.raises(LinkClosed):
            await a.read(timeout=timeout)
        await a.aclose()
        with pytest.raises(LinkClosed):
            await a.read(timeout=timeout)
        return seen

    plain, fast = await script(1e9), await script(None)
    assert fast == plain
    assert b"last" in fast and fast[-1] is LinkClosed


def test_package_re_exports_nothing() -> None:
    # each adapter is imported from its own module; no name is resolved by string at run time
    from wamcell import links

    assert not hasattr(links, "__getattr__") and not hasattr(links, "__all__")
    with pytest.raises(AttributeError):
        _ = links.open_can  # type: ignore[attr-defined]


async def test_fault_hook_drops_duplicates_and_corrupts() -> None:
    def fault(frame: CanFrame, sender: str) -> tuple[CanFrame, ...]:
        if sender != "puck3":
            return (frame,)
        return {0: (), 1: (frame, frame)}.get(frame.data[0], (CanFrame(frame.can_id, b"\xff"),))

    bus = MemoryBus(fault=fault)
    host, puck = bus.attach("host"), bus.attach("puck3")
    seen: list[str] = []
    bus.add_tap(lambda fr, who: seen.append(str(fr)))
    for b in (0, 1, 2):
        await puck.send(f(0x463, bytes([b])))
    await host.send(f(0x404, b"\x00"))  # other senders untouched
    got = [await host.recv(0) for _ in range(3)]
    assert got == [f(0x463, b"\x01"), f(0x463, b"\x01"), f(0x463, b"\xff")]
    assert await puck.recv(0) == f(0x404, b"\x00")
    assert seen == ["463#01", "463#01", "463#FF", "404#00"]
    await bus.aclose()


def test_send_nowait_is_send_on_an_immediate_bus() -> None:
    def run(nowait: bool) -> list[tuple[str, int, bytes, float]]:
        async def main() -> list[tuple[str, int, bytes, float]]:
            bus = MemoryBus(fault=lambda fr, who: (fr, fr) if fr.can_id == 0x402 else (fr,))
            a, b, c = bus.attach("a"), bus.attach("b"), bus.attach("c")
            seen: list[tuple[str, int, bytes, float]] = []
            bus.add_tap(lambda fr, who: seen.append((who, fr.can_id, fr.data, fr.timestamp)))
            assert a.immediate
            for i in range(6):
                await asyncio.sleep(0.001)
                if nowait:
                    a.send_nowait(f(0x400 + i % 3, bytes([i])))
                else:
                    await a.send(f(0x400 + i % 3, bytes([i])))
            for node in (b, c):
                while (fr := node.inbox.recv_nowait()) is not None:
                    seen.append((node.name, fr.can_id, fr.data, fr.timestamp))
            assert a.inbox.recv_nowait() is None  # not its own frames
            return seen
        return run_sim(main())

    assert run(nowait=True) == run(nowait=False)


async def test_send_nowait_refuses_closed_links_and_wire_time() -> None:
    bus = MemoryBus()
    a = bus.attach("a")
    await a.aclose()
    with pytest.raises(LinkClosed):
        a.send_nowait(f(0x400))
    timed = MemoryBus(bit_rate=1e6).attach("t")
    assert not timed.immediate
    with pytest.raises(RuntimeError, match="wire time"):
        timed.send_nowait(f(0x400))


async def test_a_listener_gets_every_frame_as_it_is_delivered() -> None:
    bus = MemoryBus()
    a, b = bus.attach("a"), bus.attach("b")
    await a.send(f(0x401, b"\x01"))  # queued before b listens: handed over first
    got: list[tuple[int, bytes]] = []
    ends: list[Exception] = []
    b.listen(lambda fr: got.append((fr.can_id, fr.data)), ends.append)
    await a.send(f(0x402, b"\x02"))
    a.send_nowait(f(0x403))
    assert got == [(0x401, b"\x01"), (0x402, b"\x02"), (0x403, b"")]  # in the sender's call
    assert b.inbox.recv_nowait() is None
    b.unlisten()  # back to queueing
    await a.send(f(0x404))
    assert got[-1] == (0x403, b"") and (await b.recv(timeout=1)).can_id == 0x404
    b.listen(lambda fr: got.append((fr.can_id, fr.data)), ends.append)
    await b.aclose()
    assert len(ends) == 1 and isinstance(ends[0], LinkClosed)
    await a.send(f(0x405))  # a closed node is off the bus
    assert got[-1] == (0x403, b"")
    with pytest.raises(LinkClosed):
        b.listen(got.append, ends.append)  # type: ignore[arg-type]
    bounded = bus.attach("c", rx_capacity=4)
    with pytest.raises(ValueError, match="rx_capacity"):
        bounded.listen(got.append, ends.append)  # type: ignore[arg-type]


async def test_a_memory_node_has_the_callback_capabilities_a_plain_link_lacks() -> None:
    """Who listens or sends without a coroutine asks the link (base.ListeningLink /
    ImmediateLink), not its type: a node says when it can; a wrapped one has neither."""
    from can_support import PlainLink

    from wamcell.links.base import CallbackLink, ImmediateLink, ListeningLink

    bus, wired = MemoryBus(), MemoryBus(bit_rate=1_000_000)
    a, bounded, slow = bus.attach("a"), bus.attach("bounded", rx_capacity=4), wired.attach("slow")
    assert isinstance(a, CallbackLink) and a.listenable and a.immediate
    assert isinstance(bounded, ListeningLink) and not bounded.listenable  # read, so it can overrun
    assert isinstance(slow, ImmediateLink) and not slow.immediate  # its sends wait for the wire
    plain = PlainLink(a)
    assert isinstance(plain, CanLink)
    assert not isinstance(plain, ListeningLink) and not isinstance(plain, ImmediateLink)
    await a.aclose()
    assert not a.listenable
    await bus.aclose()
    await wired.aclose()


async def test_the_puck_client_listens_only_where_the_link_can_be_listened_to() -> None:
    from can_support import PlainLink

    from daemons.puck.client import PuckClient

    bus = MemoryBus()
    for link, listens in ((bus.attach("open"), True), (bus.attach("bounded", rx_capacity=8), False),
                          (PlainLink(bus.attach("wrapped")), False)):
        client = PuckClient(link, SimClock())
        client.start()
        assert client._listening is listens and (client._task is None) is listens
        await client.aclose()
    await bus.aclose()
