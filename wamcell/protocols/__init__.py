"""wamcell/protocols."""
