"""POrTAL: Plan-Orchestrated Tree Assembly for Lookahead, as a service.

Layers (a solver never imports the transport):
- ``portal_service.model``: the grounded PDDL task, the uncertainty file, the simulator, beliefs.
- ``portal_service.planning``: determinize a particle and solve it with Fast Downward.
- ``portal_service.solvers``: POrTAL, POMCP, FF-Replan, hindsight optimization, bounds.
- ``portal_service.transport``: Zenoh keys, msgpack messages, MCAP recording.
"""
