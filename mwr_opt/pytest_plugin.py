"""pytest plugin of mwr-opt (being written)."""
