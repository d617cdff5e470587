"""Links (STYLE 3): one small port per kind, many adapters chosen by URL.

* CAN: :class:`wamcell.links.base.CanLink` -- ``send(frame)``, ``recv(timeout)``, async
  iteration, ``aclose()``; opened by ``open_can(url)``.
* Byte streams: :class:`wamcell.links.base.ByteStream` -- ``read``, ``write``, ``aclose``;
  opened by ``open_stream(url)``.
"""
