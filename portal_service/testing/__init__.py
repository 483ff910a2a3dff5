"""What the tests and the benchmarks share, kept in the library so that neither reaches into the
other: fault injection (:mod:`.link_relay`, a link that can be cut like a pulled cable;
:mod:`.processes`, ``portal up`` as the fault checks start it), the reference implementations
fast paths are checked against (:mod:`.reference`), a planner whose plans come back when a
test says (:mod:`.planners`), and waits for events, the canary among them, that bounds a check
that a message did not arrive (:mod:`.waits`). The service itself never imports this package.
"""
