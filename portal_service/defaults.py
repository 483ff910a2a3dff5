"""Defaults that several modules and the command line share, each said once."""

MAX_STEPS = 300
"""Actions after which an episode ends as not having reached the goal."""
PLANNER_TIME_LIMIT = 30.0
"""Seconds one Fast Downward search may take."""
JOB_TIMEOUT = 40.0
"""Seconds after which a planning job not answered is re-sent (above the planner's own limit)."""
ACTION_TIMEOUT = 30.0
"""Seconds after which an action the robot has not answered is re-sent (same seq)."""
