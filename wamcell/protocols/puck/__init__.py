"""wamcell/protocols/puck."""
