"""A real episode of the teaser for the picture tests: the simulator runs the best policy in the
world where the cup is on the kitchen table, the exact world filter follows it, and each step
becomes a StepView and the wire messages a recording of it holds."""

from __future__ import annotations

import time

from portal_service.model.belief import WorldBelief
from portal_service.model.observation import ObservationModel
from portal_service.model.simulator import Simulator
from portal_service.service.pictures import belief_of, position_of
from portal_service.transport import keys
from portal_service.transport import messages as m
from portal_service.viz import StepView

# The teaser's best policy when the cup is on the kitchen table: look there first.
TEASER_ACTIONS = ["(move start hall)", "(move hall kitchen)", "(move kitchen ktable)", "(sense ktable)",
                  "(grab cup ktable)", "(move ktable kitchen)", "(put cup kitchen)"]


def teaser_episode(problem, layout, robot: str = "robot1", episode: str = "teaser-ep"):
    """(StepViews, [(key, payload)] of the episode's Event, Actions, Observations, RobotStates
    and Stats), stamps increasing from now."""
    sim = Simulator(problem)
    wfilter = WorldBelief(problem, ObservationModel(sim))
    world = next(w for w, _p, _s in problem.iter_worlds()
                 if "(at cup ktable)" in problem.task.atoms_of(problem.initial_state(w)))
    state = problem.initial_state(world)
    t0 = time.time()
    wire = [(keys.event_key(robot), m.Event(episode=episode, kind="episode_start", stamp=t0,
                                            detail={"problem": "teaser", "algo": "portal", "seed": 1}).encode())]
    views = []
    for seq, name in enumerate(TEASER_ACTIONS, start=1):
        stamp = t0 + seq
        action = problem.task.action_index[name]
        step = sim.step(state, action)
        state = step.state
        wfilter.update(action, step.observation)
        failed = sim.describe_observation(step.observation) == "failed"
        facts = () if failed else tuple(sim.observation_facts(step.observation))
        place = position_of(layout, problem, wfilter)
        stats = {"iterations": 10 + seq, "planner_calls": 2, "seconds": 0.05 * seq}
        views.append(StepView(robot=robot, episode=episode, seq=seq, stamp=stamp, action=name,
                              observation=" ".join(facts), failed=failed, belief=belief_of(wfilter),
                              position=place, plan_branch=tuple(TEASER_ACTIONS[seq - 1:]), stats=stats,
                              events=(("replan", "new plan from kitchen"),) if seq == 3 else ()))
        x, y = layout.places[place]
        wire += [
            (keys.action_key(robot), m.Action(seq=seq, episode=episode, action=name, stamp=stamp).encode()),
            (keys.observation_key(robot), m.Observation(seq=seq, episode=episode, action=name, failed=failed,
                                                        facts=facts, reached_goal=sim.is_goal(state),
                                                        stamp=stamp + 0.5).encode()),
            (keys.state_key(robot), m.RobotState(seq=seq, episode=episode, position=place, x=x, y=y, holding=(),
                                                 stamp=stamp + 0.5).encode()),
            (keys.stats_key(robot), m.Stats(seq=seq, episode=episode, payload=stats).encode()),
        ]
    return views, wire
