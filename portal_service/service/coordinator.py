"""The coordinator: owns the solver (tree and belief), talks to the robot and the workers.

One episode: wait until the robot is heard from; then the episode loop
(:class:`~portal_service.episode.Episode`) runs with the robot as its executor
(:class:`~.exchange.RobotLink`): per step, choose an action (planning jobs go to the worker
pool), publish it with the next seq, keep planning while the robot executes it (if the solver
ponders), and take the robot's observation of that seq. An action not answered within
``action_timeout`` is published again with the same seq: the robot answers a duplicate from
memory and never executes it twice. The solver never sees the transport: it gets the pool as its
planner.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
import uuid

from portal_service.defaults import ACTION_TIMEOUT, JOB_TIMEOUT, MAX_STEPS
from portal_service.episode import GOAL, Episode, EpisodeStopped, StepRecord, scalar_info
from portal_service.model.problem import Problem
from portal_service.model.simulator import Simulator
from portal_service.planning.fast_downward import DEFAULT_CONFIG
from portal_service.service.exchange import ActionExchange, RobotLink
from portal_service.service.pictures import EpisodePictures
from portal_service.errors import ProblemError
from portal_service.scenarios.reference import ProblemRef
from portal_service.service.task_definitions import TaskDefinitions
from portal_service.service.worker_pool import WorkerPool
from portal_service.solvers.base import Budget, budget_kind
from portal_service.solvers import registry
from portal_service.solvers.registry import as_settings, build_solver, needs_planner, settings_json
from portal_service.transport import keys
from portal_service.transport import messages as m
from portal_service.transport.pubsub import MessagePublisher
from portal_service.transport.session import ZenohOptions, close_session, open_session

log = logging.getLogger(__name__)


class EpisodeAborted(Exception):
    pass


class Coordinator:
    def __init__(self, problem: Problem, robot: str, zenoh_options: ZenohOptions, algo: str, budget: Budget,
                 seed: int, ref: ProblemRef, planner_config: str = DEFAULT_CONFIG, max_steps: int = MAX_STEPS,
                 job_timeout: float = JOB_TIMEOUT, action_timeout: float = ACTION_TIMEOUT, robot_wait: float = 60.0,
                 episode: str | None = None, settings=None, setting_texts: tuple[str, ...] = ()):
        """``settings``: the solver's settings record (a map of fields is taken over its defaults);
        ``setting_texts``: the ``--setting`` texts they came from, recorded beside the record."""
        self.problem = problem
        self.sim = Simulator(problem)
        self.robot = keys.validate_robot(robot)
        self.options = zenoh_options
        self.algo = algo
        self.settings = as_settings(algo, settings)
        self.setting_texts = list(setting_texts)
        self.budget = budget
        self.seed = seed
        self.ref = ref
        self.planner_config = registry.planner_config(algo, self.settings, planner_config)
        self.max_steps = max_steps
        self.job_timeout = job_timeout
        self.action_timeout = action_timeout
        self.robot_wait = robot_wait
        self.episode = episode or uuid.uuid4().hex[:12]
        self.drops = m.DropCounter("coordinator")
        self.inbox: queue.SimpleQueue = queue.SimpleQueue()
        self.sent: dict[str, int] = {}
        self.trace: list[dict] = []
        self.pictures: EpisodePictures | None = None

    def _put(self, pub: MessagePublisher, key: str, msg: m.Message) -> None:
        pub.publish(msg)
        self.sent[key] = self.sent.get(key, 0) + 1

    def run(self, stop: threading.Event | None = None) -> dict:
        stop = stop or threading.Event()
        session = open_session(self.options)
        pool = shared = None
        try:
            akey, skey, ekey = keys.action_key(self.robot), keys.stats_key(self.robot), keys.event_key(self.robot)
            # Actions and events must not be dropped under congestion; statistics may be.
            action_pub = MessagePublisher(session, akey, m.Action)
            stats_pub = MessagePublisher(session, skey, m.Stats, block=False)
            event_pub = MessagePublisher(session, ekey, m.Event)

            self.pictures = EpisodePictures(session, self.robot, self.problem, episode=self.episode)

            def event(kind: str, detail: dict) -> None:
                self._put(event_pub, ekey, m.Event(episode=self.episode, kind=kind, detail=detail, stamp=time.time()))
                self.pictures.note(kind, detail)  # into the step's log picture

            definitions = TaskDefinitions(session)  # for workers that have not seen this task
            self._register(definitions)
            subs = [session.declare_subscriber(k, lambda s: self.inbox.put((str(s.key_expr), bytes(s.payload))))
                    for k in (keys.observation_key(self.robot), keys.state_key(self.robot))]
            self._wait_for_robot(stop)
            planner = None
            if needs_planner(self.algo, self.settings):
                shared = WorkerPool(session, self.planner_config, job_timeout=self.job_timeout)
                pool = shared.planner_for(self.episode, self.problem, robot=self.robot, episode=self.episode,
                                          on_event=event)
                pool.roster.wait_for(lambda alive: len(alive) > 0, timeout=10.0)
                planner = pool
            solver = build_solver(self.algo, self.problem, planner, self.seed, self.settings, self.budget,
                                  simulator=self.sim)
            event("episode_start", {**self.ref.record(), "algo": self.algo, "seed": self.seed,
                                    "iterations": (self.budget.iterations or 0) if self.budget else 0,
                                    "seconds": float(self.budget.seconds or 0.0) if self.budget else 0.0,
                                    "budget": budget_kind(self.budget),
                                    "planner_config": self.planner_config, "problem_id": self.problem.problem_id,
                                    "settings": self.setting_texts, "solver_settings": settings_json(self.settings),
                                    "workers": sorted(pool.roster.alive()) if pool else []})
            result = self._episode(solver, action_pub, akey, stats_pub, skey, event, stop)
            event("episode_end", {"steps": result["steps"], "cost": result["cost"], "reached_goal": result["reached_goal"]})
            result["sent"] = dict(self.sent)
            result["pictures"] = self.pictures.figures()
            result["dropped"] = self.drops.total()
            if pool is not None:
                result["pool"] = dict(pool.stats)
                result["jobs_per_worker"] = dict(sorted(pool.jobs_sent.items()))
                result["dropped"] += pool.drops.total()
                for key, n in pool.sent.items():
                    result["sent"][key] = result["sent"].get(key, 0) + n
            for sub in subs:
                sub.undeclare()
            definitions.close()
            return result
        finally:
            if self.pictures is not None:
                self.pictures.close()
            if pool is not None:
                pool.close()
            if shared is not None:
                shared.close()
            close_session(session)

    def _register(self, definitions: TaskDefinitions) -> None:
        try:
            definitions.register(self.problem.problem_id, m.ProblemSource(**self.ref.wire()))
        except (ProblemError, m.MessageError) as exc:  # e.g. a folder's file over the size limit
            log.warning("task %s has no definition to hand out (workers must be given the problem): %s",
                        self.problem.problem_id, exc)

    def _wait_for_robot(self, stop: threading.Event) -> None:
        deadline = time.perf_counter() + self.robot_wait
        while not stop.is_set() and time.perf_counter() < deadline:
            try:
                key, payload = self.inbox.get(timeout=0.1)
            except queue.Empty:
                continue
            if key == keys.state_key(self.robot) and m.decode_or_drop(payload, m.RobotState, key, self.drops):
                return
        raise EpisodeAborted(f"no robot answered on {keys.state_key(self.robot)} within {self.robot_wait:g} s")

    def _episode(self, solver, action_pub, akey, stats_pub, skey, event, stop) -> dict:
        def check_stop() -> None:
            if stop.is_set():
                raise EpisodeStopped("stopped")

        def on_step(record: StepRecord) -> None:
            self._put(stats_pub, skey, m.Stats(seq=record.step, episode=self.episode, payload=scalar_info(record.info)))
            if record.surprise:
                event("unexpected_observation", {"seq": record.step, "action": record.action,
                                                 "observation": record.observation[:m.MAX_TEXT_LEN],
                                                 "recovery": record.surprise[:m.MAX_TEXT_LEN]})
            self.trace.append({"step": record.step, "action": record.action, "observation": record.observation,
                               "info": record.info})
            self.pictures.after_step(record, episode.belief)
            for key, n in self.pictures.sent.items():  # the recorder is told what to expect
                self.sent[key] = n

        def unknown(obs, atoms) -> None:
            event("unexpected_observation", {"seq": obs.seq, "action": obs.action,
                                             "unknown_atoms": tuple(a[:m.MAX_TEXT_LEN] for a in atoms[:m.MAX_DETAIL_LIST])})

        exchange = ActionExchange(self.inbox, self.robot, self.episode, self.problem.task.atom_index, self.drops,
                                  self.action_timeout, resend=lambda action: self._put(action_pub, akey, action),
                                  check_stop=check_stop, log=log)
        link = RobotLink(exchange, self.sim, self.episode, lambda msg, _new: self._put(action_pub, akey, msg),
                         unknown=unknown)
        episode = Episode(solver, link, self.max_steps, on_step, stop=lambda: "stopped" if stop.is_set() else None)
        end = episode.run()
        return {"outcome": end.outcome, "reason": end.reason, "algo": self.algo, "seed": self.seed, "episode": self.episode, "steps": episode.steps,
                "cost": episode.cost, "reached_goal": end.outcome == GOAL, "actions": episode.action_names(),
                "seconds": episode.seconds(), "surprises": episode.belief.surprises, "trace": self.trace}
