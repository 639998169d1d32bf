"""Browser 3D playback of run logs with meshcat (loopback-only server, HTML export)."""
