"""What the tests and the benchmarks share, kept in the library so that neither reaches into the
other: fault injection (:mod:`.link_relay`, a link that can be cut like a pulled cable;
:mod:`.processes`, ``portal up`` as the fault checks start it), the reference implementations
fast paths are checked against (:mod:`.reference`), and a planner whose plans come back when a
test says (:mod:`.planners`). The service itself never imports this package.
"""
