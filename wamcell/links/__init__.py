"""Links (STYLE 3): one small port per kind, many adapters chosen by URL.

* CAN: :class:`wamcell.links.base.CanLink` -- ``send(frame)``, ``recv(timeout)``, async
  iteration, ``aclose()``; opened by :func:`open_can` (``socketcan://can0``,
  ``socketcand://127.0.0.1:29536/can0``, ``virtual://name``), or in memory on (simulated)
  loop time by :class:`MemoryBus` ``.attach()``; served over TCP by
  :class:`SocketcandServer`; logged with :mod:`wamcell.links.candump`.
* Byte streams: :class:`wamcell.links.base.ByteStream` -- ``read``, ``write``, ``aclose``;
  opened by :func:`open_stream` (``tcp://host:port``, serial/pty/device paths), in memory by
  :func:`memory_stream_pair`, served by :class:`StreamServer`, ptys by :func:`open_pty`.

The adapters are imported on first use (``from wamcell.links import open_can``), so code that
needs only the ports (``wamcell.links.base``) does not load python-can or pyserial.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from wamcell.links.base import ByteStream, CanLink
    from wamcell.links.bridge import bridge
    from wamcell.links.can import open_can
    from wamcell.links.memory import MemoryBus, memory_stream_pair
    from wamcell.links.socketcand_server import SocketcandServer
    from wamcell.links.stream import StreamServer, open_pty, open_stream

_WHERE = {
    "ByteStream": "base", "CanLink": "base", "bridge": "bridge", "open_can": "can",
    "MemoryBus": "memory", "memory_stream_pair": "memory", "SocketcandServer": "socketcand_server",
    "StreamServer": "stream", "open_pty": "stream", "open_stream": "stream",
}

__all__ = [
    "ByteStream", "CanLink", "MemoryBus", "SocketcandServer", "StreamServer", "bridge",
    "memory_stream_pair", "open_can", "open_pty", "open_stream",
]


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(importlib.import_module(f"wamcell.links.{_WHERE[name]}"), name)
    raise AttributeError(f"module 'wamcell.links' has no attribute {name!r}")
