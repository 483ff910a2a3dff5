"""Benchmark scripts: each measures contenders side by side and prints the figures (run from the
checkout's root as ``python -m bench.<script>``). They import the library and each other, never
the tests; what they share with the tests lives in :mod:`portal_service.testing`."""
