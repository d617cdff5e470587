"""wamcell core: shared by every part of the workcell stack.

Holds the wire codecs (``wamcell.protocols``), links (``wamcell.links``), configuration
loading (``wamcell.config``), the error tree (``wamcell.errors``), the clock
(``wamcell.clock``) and the WAM model data (``wamcell.wam_data``).
"""

__version__ = "0.1.0"
