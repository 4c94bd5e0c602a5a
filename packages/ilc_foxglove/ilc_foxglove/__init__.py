"""Live 3D view of the learning loop over the Foxglove WebSocket protocol."""
