"""Host-side programs: per-arm daemon, puck and rail drivers, systemd glue, telemetry."""
