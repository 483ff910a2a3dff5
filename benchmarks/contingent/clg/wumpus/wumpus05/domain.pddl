; Converted by `portal import contingent` from bonetblai/cp2fsc-and-replanner at 87bdf04: benchmarks/replanner/CLG/wumpus/wumpus05/d.pddl and benchmarks/replanner/CLG/wumpus/wumpus05/p.pddl.
; Knowledge rule (docs/MODELLING.md, 'Contingent benchmarks'): a precondition or goal literal (P ...)
; on an uncertain predicate also needs (not (possibly-not-P ...)): no candidate left says otherwise.
; P-given is P in each candidate's worlds; a sensing action rules out the candidates it contradicts.
(define (domain wumpus)
  (:requirements
    :typing
    :negative-preconditions
    :disjunctive-preconditions
    :existential-preconditions
    :universal-preconditions
    :conditional-effects
    :derived-predicates)

  (:types pos entity candidate)

  (:constants
    p1-1 p1-2 p1-3 p1-4 p1-5 p2-1 p2-2 p2-3 p2-4 p2-5 p3-1 p3-2 p3-3 p3-4 p3-5 p4-1 p4-2 p4-3
    p4-4 p4-5 p5-1 p5-2 p5-3 p5-4 p5-5 - pos)

  (:predicates
    (adj ?i - pos ?j - pos)
    (at ?i - pos)
    (safe ?i - pos)
    (wumpus-at ?x - pos)
    (alive)
    (stench ?i - pos)
    (gold-at ?i - pos)
    (got-the-treasure)
    (breeze ?i - pos)
    (pit-at ?p - pos)
    (ruled-out ?cand - candidate)
    (candidate-of ?cand - candidate ?part - entity)
    (breeze-given ?cand - candidate ?a0 - pos)
    (breeze-depends-on ?part - entity ?a0 - pos)
    (pit-at-given ?cand - candidate ?a0 - pos)
    (pit-at-depends-on ?part - entity ?a0 - pos)
    (safe-given ?cand - candidate ?a0 - pos)
    (safe-depends-on ?part - entity ?a0 - pos)
    (stench-given ?cand - candidate ?a0 - pos)
    (stench-depends-on ?part - entity ?a0 - pos)
    (wumpus-at-given ?cand - candidate ?a0 - pos)
    (wumpus-at-depends-on ?part - entity ?a0 - pos)
    (possibly-not-safe ?a0 - pos))

  (:derived (possibly-not-safe ?a0 - pos)
    (exists (?cand - candidate ?part - entity)
      (and
        (candidate-of ?cand ?part)
        (safe-depends-on ?part ?a0)
        (not (ruled-out ?cand))
        (not (safe-given ?cand ?a0)))))

  (:action move
    :parameters (?i - pos ?j - pos)
    :precondition (and (adj ?i ?j) (at ?i) (alive) (safe ?j) (not (possibly-not-safe ?j)))
    :effect (and (not (at ?i)) (at ?j)))

  (:action smell_wumpus
    :parameters (?pos - pos)
    :precondition (and (alive) (at ?pos))
    :effect (and
                (forall (?cand - candidate ?part - entity)
                  (and
                    (when
                      (and
                        (candidate-of ?cand ?part)
                        (stench-depends-on ?part ?pos)
                        (stench ?pos)
                        (not (stench-given ?cand ?pos)))
                      (ruled-out ?cand))
                    (when
                      (and
                        (candidate-of ?cand ?part)
                        (stench-depends-on ?part ?pos)
                        (not (stench ?pos))
                        (stench-given ?cand ?pos))
                      (ruled-out ?cand))))))

  (:action feel-breeze
    :parameters (?pos - pos)
    :precondition (and (alive) (at ?pos))
    :effect (and
                (forall (?cand - candidate ?part - entity)
                  (and
                    (when
                      (and
                        (candidate-of ?cand ?part)
                        (breeze-depends-on ?part ?pos)
                        (breeze ?pos)
                        (not (breeze-given ?cand ?pos)))
                      (ruled-out ?cand))
                    (when
                      (and
                        (candidate-of ?cand ?part)
                        (breeze-depends-on ?part ?pos)
                        (not (breeze ?pos))
                        (breeze-given ?cand ?pos))
                      (ruled-out ?cand))))))

  (:action grab
    :parameters (?i - pos)
    :precondition (and (at ?i) (gold-at ?i) (alive))
    :effect (and (got-the-treasure) (not (gold-at ?i)))))
