"""What the tests and the benchmarks share, kept in the library so that neither reaches into the
other: fault injection (:mod:`.link_relay`, a link that can be cut like a pulled cable) and the
reference implementations fast paths are checked against (:mod:`.reference`). The service
itself never imports this package.
"""
