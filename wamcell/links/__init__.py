"""wamcell/links."""
