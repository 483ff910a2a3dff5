"""The limit: reference values no online planner can beat (the clairvoyant bound, the exact
POMDP optimum and its policy), kept apart from the online solvers that are measured against them."""
