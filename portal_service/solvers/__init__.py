"""Online solvers: each offers ``act() -> (action, info)`` and ``update(action, observation)``."""
