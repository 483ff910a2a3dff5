"""The Fast Downward planning worker, served over Zenoh."""
