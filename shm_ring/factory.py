"""Build a ring node from its config: the backend is chosen by ``RingConfig.transport``."""

from __future__ import annotations

from shm_ring.backend import RingBackend
from shm_ring.config import RingConfig
from shm_ring.memory import MemoryRing
from shm_ring.node import RingNode
from wamcell.clock import Clock
from wamcell.errors import ConfigError


def make_backend(config: RingConfig, memory: MemoryRing | None = None) -> RingBackend:
    """The backend for ``config``; the memory transport needs the process's shared ``memory`` ring.

    zenoh is imported only here, for the zenoh transport: the simulated-time runner never
    loads it.
    """
    if config.transport == "memory":
        if memory is None:
            raise ConfigError("ring.transport = \"memory\" needs the runner's MemoryRing",
                              key="transport", value=config.transport,
                              expected="\"zenoh\" outside the one-process runner")
        return memory.backend(config.node_id)
    from shm_ring.zenoh_backend import ZenohBackend

    return ZenohBackend(config.zenoh, config.name)


def make_node(config: RingConfig, clock: Clock, *, memory: MemoryRing | None = None,
              incarnation: int | None = None) -> RingNode:
    """A ring node for ``config`` (not yet opened: ``async with make_node(...) as ring``)."""
    return RingNode(config, make_backend(config, memory), clock, incarnation=incarnation)
