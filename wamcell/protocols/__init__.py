"""Pure wire codecs (STYLE 1): no sockets, no asyncio, no clock. Imported by host and device role."""
