"""wamcell/protocols/galil."""
