"""The distributed service: coordinator, worker pool client, launcher and replay (over Zenoh)."""
