"""Live view of a run: a Foxglove WebSocket bridge and its layout."""
