"""The driver's per-cycle shortcuts give what their plain forms give.

* The packed torques are built from the puck torques as Python floats (``tolist``) instead of
  numpy scalars (``list``): the same frames, the same errors, for every value the codec takes.
* The client's GET frames are built once per (node, property) and sent again: each is the
  frame ``make_get`` makes, and a bad node or id raises every time, leaving no waiter.
* A torque vector that is not 7 finite numbers is refused, whichever the bad entry.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from puck_cell import open_cell

from daemons.puck.client import PuckClient
from wamcell.clock import SimClock, run_sim
from wamcell.errors import ControlError, ProtocolError
from wamcell.links.memory import MemoryBus
from wamcell.protocols.frame import CanFrame
from wamcell.protocols.puck import make_get, make_wam_torques


def _frames_or_error(values: list[float] | list[np.float64]) -> tuple[CanFrame, CanFrame] | str:
    try:
        return make_wam_torques(values)
    except ProtocolError as e:
        return str(e)


def test_torques_from_python_floats_are_the_numpy_scalars_frames() -> None:
    rng = np.random.default_rng(10)
    edges = [0.0, -0.0, -0.5, 0.5, 8190.999, 8191.0, 8191.5, -8191.0, -8191.5, -8192.0, 1e300,
             -1e300, math.inf, -math.inf, math.nan, 5e-324, -5e-324]
    rows = [rng.normal(0.0, 4000.0, 7) for _ in range(2000)]
    rows += [np.array([e] * 7) for e in edges] + [rng.choice(edges, 7) for _ in range(200)]
    errors = 0
    for pt in rows:
        plain, fast = _frames_or_error(list(pt)), _frames_or_error(pt.tolist())
        assert fast == plain
        if isinstance(plain, str):
            errors += 1
        else:
            assert [f.data for f in fast] == [f.data for f in plain]  # type: ignore[union-attr]
    assert errors > 0  # NaN raised alike


def test_gets_built_once_are_make_gets_and_bad_ones_raise_every_time() -> None:
    async def main() -> None:
        bus = MemoryBus("wam")
        client = PuckClient(bus.attach("host"), SimClock())
        pucks = bus.attach("pucks")
        sent: list[CanFrame] = []
        for _ in range(3):
            for node, pid in ((10, 8), (1, 48), (31, 0), (0, 127)):
                fut = await client.request(node, pid)
                sent.append(await pucks.recv(1.0))
                assert sent[-1] == make_get(node, pid) and sent[-1].data == make_get(node, pid).data
                fut.cancel()
            for node, pid in ((32, 8), (1, 128), (-1, 0)):
                with pytest.raises(ProtocolError):
                    await client.request(node, pid)
                assert not client._waiters.get((node, pid))
        assert len(sent) == 12
        await client.aclose()
        await bus.aclose()

    run_sim(main())


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_torques_that_are_not_finite_are_refused(bad: float) -> None:
    async def main() -> None:
        cell = await open_cell()
        try:
            n = len(cell.host_frames())
            for i in range(7):
                tau = np.zeros(7)
                tau[i] = bad
                with pytest.raises(ControlError, match="7 finite"):
                    await cell.drv.torques(tau)
                with pytest.raises(ControlError, match="7 finite"):
                    await cell.drv.cycle(tau)
            with pytest.raises(ControlError, match="7 finite"):
                await cell.drv.torques(np.zeros(6))
            assert len(cell.host_frames()) == n  # nothing was sent
        finally:
            await cell.close()

    run_sim(main())
