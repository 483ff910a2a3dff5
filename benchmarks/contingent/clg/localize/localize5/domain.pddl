; Converted by `portal import contingent` from bonetblai/cp2fsc-and-replanner at 87bdf04: benchmarks/replanner/CLG/localize/localize5/d.pddl and benchmarks/replanner/CLG/localize/localize5/p.pddl.
; Knowledge rule (docs/MODELLING.md, 'Contingent benchmarks'): a precondition or goal literal (P ...)
; on an uncertain predicate also needs (not (possibly-not-P ...)): no candidate left says otherwise.
; P-given is P in each candidate's worlds; a sensing action rules out the candidates it contradicts.
(define (domain sliding-doors)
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
    (ok)
    (at ?i - object)
    (free-up)
    (free-down)
    (free-left)
    (free-right)
    (ruled-out ?cand - candidate)
    (candidate-of ?cand - candidate ?part - entity)
    (at-given ?cand - candidate ?a0 - object)
    (at-depends-on ?part - entity ?a0 - object)
    (free-down-given ?cand - candidate)
    (free-down-depends-on ?part - entity)
    (free-left-given ?cand - candidate)
    (free-left-depends-on ?part - entity)
    (free-right-given ?cand - candidate)
    (free-right-depends-on ?part - entity)
    (free-up-given ?cand - candidate)
    (free-up-depends-on ?part - entity)
    (possibly-not-at ?a0 - object)
    (possibly-not-free-down)
    (possibly-not-free-left)
    (possibly-not-free-right)
    (possibly-not-free-up))

  (:derived (possibly-not-at ?a0 - object)
    (exists (?cand - candidate ?part - entity)
      (and
        (candidate-of ?cand ?part)
        (at-depends-on ?part ?a0)
        (not (ruled-out ?cand))
        (not (at-given ?cand ?a0)))))

  (:derived (possibly-not-free-down)
    (exists (?cand - candidate ?part - entity)
      (and
        (candidate-of ?cand ?part)
        (free-down-depends-on ?part)
        (not (ruled-out ?cand))
        (not (free-down-given ?cand)))))

  (:derived (possibly-not-free-left)
    (exists (?cand - candidate ?part - entity)
      (and
        (candidate-of ?cand ?part)
        (free-left-depends-on ?part)
        (not (ruled-out ?cand))
        (not (free-left-given ?cand)))))

  (:derived (possibly-not-free-right)
    (exists (?cand - candidate ?part - entity)
      (and
        (candidate-of ?cand ?part)
        (free-right-depends-on ?part)
        (not (ruled-out ?cand))
        (not (free-right-given ?cand)))))

  (:derived (possibly-not-free-up)
    (exists (?cand - candidate ?part - entity)
      (and
        (candidate-of ?cand ?part)
        (free-up-depends-on ?part)
        (not (ruled-out ?cand))
        (not (free-up-given ?cand)))))

  (:action sense-up
    :parameters ()
    :effect (and
                (forall (?cand - candidate ?part - entity)
                  (and
                    (when
                      (and
                        (candidate-of ?cand ?part)
                        (free-up-depends-on ?part)
                        (free-up)
                        (not (free-up-given ?cand)))
                      (ruled-out ?cand))
                    (when
                      (and
                        (candidate-of ?cand ?part)
                        (free-up-depends-on ?part)
                        (not (free-up))
                        (free-up-given ?cand))
                      (ruled-out ?cand))))))

  (:action sense-down
    :parameters ()
    :effect (and
                (forall (?cand - candidate ?part - entity)
                  (and
                    (when
                      (and
                        (candidate-of ?cand ?part)
                        (free-down-depends-on ?part)
                        (free-down)
                        (not (free-down-given ?cand)))
                      (ruled-out ?cand))
                    (when
                      (and
                        (candidate-of ?cand ?part)
                        (free-down-depends-on ?part)
                        (not (free-down))
                        (free-down-given ?cand))
                      (ruled-out ?cand))))))

  (:action sense-left
    :parameters ()
    :effect (and
                (forall (?cand - candidate ?part - entity)
                  (and
                    (when
                      (and
                        (candidate-of ?cand ?part)
                        (free-left-depends-on ?part)
                        (free-left)
                        (not (free-left-given ?cand)))
                      (ruled-out ?cand))
                    (when
                      (and
                        (candidate-of ?cand ?part)
                        (free-left-depends-on ?part)
                        (not (free-left))
                        (free-left-given ?cand))
                      (ruled-out ?cand))))))

  (:action sense-right
    :parameters ()
    :effect (and
                (forall (?cand - candidate ?part - entity)
                  (and
                    (when
                      (and
                        (candidate-of ?cand ?part)
                        (free-right-depends-on ?part)
                        (free-right)
                        (not (free-right-given ?cand)))
                      (ruled-out ?cand))
                    (when
                      (and
                        (candidate-of ?cand ?part)
                        (free-right-depends-on ?part)
                        (not (free-right))
                        (free-right-given ?cand))
                      (ruled-out ?cand))))))

  (:action move-up
    :parameters ()
    :precondition (and (ok) (free-up) (not (possibly-not-free-up)))
    :effect (and
                (not (ok))
                (when (and (at p1-1)) (and (at p1-2) (not (at p1-1))))
                (when (and (at p5-1)) (and (at p5-2) (not (at p5-1))))
                (when (and (at p1-2)) (and (at p1-3) (not (at p1-2))))
                (when (and (at p5-2)) (and (at p5-3) (not (at p5-2))))
                (when (and (at p1-3)) (and (at p1-4) (not (at p1-3))))
                (when (and (at p5-3)) (and (at p5-4) (not (at p5-3))))
                (when (and (at p1-4)) (and (at p1-5) (not (at p1-4))))
                (when (and (at p5-4)) (and (at p5-5) (not (at p5-4))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p1-2)
                      (and
                        (or
                          (and (at-depends-on ?part p1-1) (at-given ?cand p1-1))
                          (and (not (at-depends-on ?part p1-1)) (at p1-1)))))
                    (at-given ?cand p1-2)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p1-1)
                      (and
                        (or
                          (and (at-depends-on ?part p1-1) (at-given ?cand p1-1))
                          (and (not (at-depends-on ?part p1-1)) (at p1-1)))))
                    (not (at-given ?cand p1-1))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p5-2)
                      (and
                        (or
                          (and (at-depends-on ?part p5-1) (at-given ?cand p5-1))
                          (and (not (at-depends-on ?part p5-1)) (at p5-1)))))
                    (at-given ?cand p5-2)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p5-1)
                      (and
                        (or
                          (and (at-depends-on ?part p5-1) (at-given ?cand p5-1))
                          (and (not (at-depends-on ?part p5-1)) (at p5-1)))))
                    (not (at-given ?cand p5-1))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p1-3)
                      (and
                        (or
                          (and (at-depends-on ?part p1-2) (at-given ?cand p1-2))
                          (and (not (at-depends-on ?part p1-2)) (at p1-2)))))
                    (at-given ?cand p1-3)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p1-2)
                      (and
                        (or
                          (and (at-depends-on ?part p1-2) (at-given ?cand p1-2))
                          (and (not (at-depends-on ?part p1-2)) (at p1-2)))))
                    (not (at-given ?cand p1-2))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p5-3)
                      (and
                        (or
                          (and (at-depends-on ?part p5-2) (at-given ?cand p5-2))
                          (and (not (at-depends-on ?part p5-2)) (at p5-2)))))
                    (at-given ?cand p5-3)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p5-2)
                      (and
                        (or
                          (and (at-depends-on ?part p5-2) (at-given ?cand p5-2))
                          (and (not (at-depends-on ?part p5-2)) (at p5-2)))))
                    (not (at-given ?cand p5-2))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p1-4)
                      (and
                        (or
                          (and (at-depends-on ?part p1-3) (at-given ?cand p1-3))
                          (and (not (at-depends-on ?part p1-3)) (at p1-3)))))
                    (at-given ?cand p1-4)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p1-3)
                      (and
                        (or
                          (and (at-depends-on ?part p1-3) (at-given ?cand p1-3))
                          (and (not (at-depends-on ?part p1-3)) (at p1-3)))))
                    (not (at-given ?cand p1-3))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p5-4)
                      (and
                        (or
                          (and (at-depends-on ?part p5-3) (at-given ?cand p5-3))
                          (and (not (at-depends-on ?part p5-3)) (at p5-3)))))
                    (at-given ?cand p5-4)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p5-3)
                      (and
                        (or
                          (and (at-depends-on ?part p5-3) (at-given ?cand p5-3))
                          (and (not (at-depends-on ?part p5-3)) (at p5-3)))))
                    (not (at-given ?cand p5-3))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p1-5)
                      (and
                        (or
                          (and (at-depends-on ?part p1-4) (at-given ?cand p1-4))
                          (and (not (at-depends-on ?part p1-4)) (at p1-4)))))
                    (at-given ?cand p1-5)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p1-4)
                      (and
                        (or
                          (and (at-depends-on ?part p1-4) (at-given ?cand p1-4))
                          (and (not (at-depends-on ?part p1-4)) (at p1-4)))))
                    (not (at-given ?cand p1-4))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p5-5)
                      (and
                        (or
                          (and (at-depends-on ?part p5-4) (at-given ?cand p5-4))
                          (and (not (at-depends-on ?part p5-4)) (at p5-4)))))
                    (at-given ?cand p5-5)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p5-4)
                      (and
                        (or
                          (and (at-depends-on ?part p5-4) (at-given ?cand p5-4))
                          (and (not (at-depends-on ?part p5-4)) (at p5-4)))))
                    (not (at-given ?cand p5-4))))))

  (:action move-down
    :parameters ()
    :precondition (and (ok) (free-down) (not (possibly-not-free-down)))
    :effect (and
                (not (ok))
                (when (and (at p1-2)) (and (at p1-1) (not (at p1-2))))
                (when (and (at p5-2)) (and (at p5-1) (not (at p5-2))))
                (when (and (at p1-3)) (and (at p1-2) (not (at p1-3))))
                (when (and (at p5-3)) (and (at p5-2) (not (at p5-3))))
                (when (and (at p1-4)) (and (at p1-3) (not (at p1-4))))
                (when (and (at p5-4)) (and (at p5-3) (not (at p5-4))))
                (when (and (at p1-5)) (and (at p1-4) (not (at p1-5))))
                (when (and (at p5-5)) (and (at p5-4) (not (at p5-5))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p1-1)
                      (and
                        (or
                          (and (at-depends-on ?part p1-2) (at-given ?cand p1-2))
                          (and (not (at-depends-on ?part p1-2)) (at p1-2)))))
                    (at-given ?cand p1-1)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p1-2)
                      (and
                        (or
                          (and (at-depends-on ?part p1-2) (at-given ?cand p1-2))
                          (and (not (at-depends-on ?part p1-2)) (at p1-2)))))
                    (not (at-given ?cand p1-2))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p5-1)
                      (and
                        (or
                          (and (at-depends-on ?part p5-2) (at-given ?cand p5-2))
                          (and (not (at-depends-on ?part p5-2)) (at p5-2)))))
                    (at-given ?cand p5-1)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p5-2)
                      (and
                        (or
                          (and (at-depends-on ?part p5-2) (at-given ?cand p5-2))
                          (and (not (at-depends-on ?part p5-2)) (at p5-2)))))
                    (not (at-given ?cand p5-2))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p1-2)
                      (and
                        (or
                          (and (at-depends-on ?part p1-3) (at-given ?cand p1-3))
                          (and (not (at-depends-on ?part p1-3)) (at p1-3)))))
                    (at-given ?cand p1-2)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p1-3)
                      (and
                        (or
                          (and (at-depends-on ?part p1-3) (at-given ?cand p1-3))
                          (and (not (at-depends-on ?part p1-3)) (at p1-3)))))
                    (not (at-given ?cand p1-3))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p5-2)
                      (and
                        (or
                          (and (at-depends-on ?part p5-3) (at-given ?cand p5-3))
                          (and (not (at-depends-on ?part p5-3)) (at p5-3)))))
                    (at-given ?cand p5-2)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p5-3)
                      (and
                        (or
                          (and (at-depends-on ?part p5-3) (at-given ?cand p5-3))
                          (and (not (at-depends-on ?part p5-3)) (at p5-3)))))
                    (not (at-given ?cand p5-3))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p1-3)
                      (and
                        (or
                          (and (at-depends-on ?part p1-4) (at-given ?cand p1-4))
                          (and (not (at-depends-on ?part p1-4)) (at p1-4)))))
                    (at-given ?cand p1-3)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p1-4)
                      (and
                        (or
                          (and (at-depends-on ?part p1-4) (at-given ?cand p1-4))
                          (and (not (at-depends-on ?part p1-4)) (at p1-4)))))
                    (not (at-given ?cand p1-4))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p5-3)
                      (and
                        (or
                          (and (at-depends-on ?part p5-4) (at-given ?cand p5-4))
                          (and (not (at-depends-on ?part p5-4)) (at p5-4)))))
                    (at-given ?cand p5-3)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p5-4)
                      (and
                        (or
                          (and (at-depends-on ?part p5-4) (at-given ?cand p5-4))
                          (and (not (at-depends-on ?part p5-4)) (at p5-4)))))
                    (not (at-given ?cand p5-4))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p1-4)
                      (and
                        (or
                          (and (at-depends-on ?part p1-5) (at-given ?cand p1-5))
                          (and (not (at-depends-on ?part p1-5)) (at p1-5)))))
                    (at-given ?cand p1-4)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p1-5)
                      (and
                        (or
                          (and (at-depends-on ?part p1-5) (at-given ?cand p1-5))
                          (and (not (at-depends-on ?part p1-5)) (at p1-5)))))
                    (not (at-given ?cand p1-5))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p5-4)
                      (and
                        (or
                          (and (at-depends-on ?part p5-5) (at-given ?cand p5-5))
                          (and (not (at-depends-on ?part p5-5)) (at p5-5)))))
                    (at-given ?cand p5-4)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p5-5)
                      (and
                        (or
                          (and (at-depends-on ?part p5-5) (at-given ?cand p5-5))
                          (and (not (at-depends-on ?part p5-5)) (at p5-5)))))
                    (not (at-given ?cand p5-5))))))

  (:action move-left
    :parameters ()
    :precondition (and (ok) (free-left) (not (possibly-not-free-left)))
    :effect (and
                (not (ok))
                (when (and (at p2-1)) (and (at p1-1) (not (at p2-1))))
                (when (and (at p3-1)) (and (at p2-1) (not (at p3-1))))
                (when (and (at p4-1)) (and (at p3-1) (not (at p4-1))))
                (when (and (at p5-1)) (and (at p4-1) (not (at p5-1))))
                (when (and (at p2-3)) (and (at p1-3) (not (at p2-3))))
                (when (and (at p3-3)) (and (at p2-3) (not (at p3-3))))
                (when (and (at p4-3)) (and (at p3-3) (not (at p4-3))))
                (when (and (at p5-3)) (and (at p4-3) (not (at p5-3))))
                (when (and (at p2-5)) (and (at p1-5) (not (at p2-5))))
                (when (and (at p3-5)) (and (at p2-5) (not (at p3-5))))
                (when (and (at p4-5)) (and (at p3-5) (not (at p4-5))))
                (when (and (at p5-5)) (and (at p4-5) (not (at p5-5))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p1-1)
                      (and
                        (or
                          (and (at-depends-on ?part p2-1) (at-given ?cand p2-1))
                          (and (not (at-depends-on ?part p2-1)) (at p2-1)))))
                    (at-given ?cand p1-1)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p2-1)
                      (and
                        (or
                          (and (at-depends-on ?part p2-1) (at-given ?cand p2-1))
                          (and (not (at-depends-on ?part p2-1)) (at p2-1)))))
                    (not (at-given ?cand p2-1))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p2-1)
                      (and
                        (or
                          (and (at-depends-on ?part p3-1) (at-given ?cand p3-1))
                          (and (not (at-depends-on ?part p3-1)) (at p3-1)))))
                    (at-given ?cand p2-1)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p3-1)
                      (and
                        (or
                          (and (at-depends-on ?part p3-1) (at-given ?cand p3-1))
                          (and (not (at-depends-on ?part p3-1)) (at p3-1)))))
                    (not (at-given ?cand p3-1))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p3-1)
                      (and
                        (or
                          (and (at-depends-on ?part p4-1) (at-given ?cand p4-1))
                          (and (not (at-depends-on ?part p4-1)) (at p4-1)))))
                    (at-given ?cand p3-1)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p4-1)
                      (and
                        (or
                          (and (at-depends-on ?part p4-1) (at-given ?cand p4-1))
                          (and (not (at-depends-on ?part p4-1)) (at p4-1)))))
                    (not (at-given ?cand p4-1))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p4-1)
                      (and
                        (or
                          (and (at-depends-on ?part p5-1) (at-given ?cand p5-1))
                          (and (not (at-depends-on ?part p5-1)) (at p5-1)))))
                    (at-given ?cand p4-1)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p5-1)
                      (and
                        (or
                          (and (at-depends-on ?part p5-1) (at-given ?cand p5-1))
                          (and (not (at-depends-on ?part p5-1)) (at p5-1)))))
                    (not (at-given ?cand p5-1))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p1-3)
                      (and
                        (or
                          (and (at-depends-on ?part p2-3) (at-given ?cand p2-3))
                          (and (not (at-depends-on ?part p2-3)) (at p2-3)))))
                    (at-given ?cand p1-3)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p2-3)
                      (and
                        (or
                          (and (at-depends-on ?part p2-3) (at-given ?cand p2-3))
                          (and (not (at-depends-on ?part p2-3)) (at p2-3)))))
                    (not (at-given ?cand p2-3))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p2-3)
                      (and
                        (or
                          (and (at-depends-on ?part p3-3) (at-given ?cand p3-3))
                          (and (not (at-depends-on ?part p3-3)) (at p3-3)))))
                    (at-given ?cand p2-3)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p3-3)
                      (and
                        (or
                          (and (at-depends-on ?part p3-3) (at-given ?cand p3-3))
                          (and (not (at-depends-on ?part p3-3)) (at p3-3)))))
                    (not (at-given ?cand p3-3))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p3-3)
                      (and
                        (or
                          (and (at-depends-on ?part p4-3) (at-given ?cand p4-3))
                          (and (not (at-depends-on ?part p4-3)) (at p4-3)))))
                    (at-given ?cand p3-3)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p4-3)
                      (and
                        (or
                          (and (at-depends-on ?part p4-3) (at-given ?cand p4-3))
                          (and (not (at-depends-on ?part p4-3)) (at p4-3)))))
                    (not (at-given ?cand p4-3))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p4-3)
                      (and
                        (or
                          (and (at-depends-on ?part p5-3) (at-given ?cand p5-3))
                          (and (not (at-depends-on ?part p5-3)) (at p5-3)))))
                    (at-given ?cand p4-3)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p5-3)
                      (and
                        (or
                          (and (at-depends-on ?part p5-3) (at-given ?cand p5-3))
                          (and (not (at-depends-on ?part p5-3)) (at p5-3)))))
                    (not (at-given ?cand p5-3))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p1-5)
                      (and
                        (or
                          (and (at-depends-on ?part p2-5) (at-given ?cand p2-5))
                          (and (not (at-depends-on ?part p2-5)) (at p2-5)))))
                    (at-given ?cand p1-5)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p2-5)
                      (and
                        (or
                          (and (at-depends-on ?part p2-5) (at-given ?cand p2-5))
                          (and (not (at-depends-on ?part p2-5)) (at p2-5)))))
                    (not (at-given ?cand p2-5))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p2-5)
                      (and
                        (or
                          (and (at-depends-on ?part p3-5) (at-given ?cand p3-5))
                          (and (not (at-depends-on ?part p3-5)) (at p3-5)))))
                    (at-given ?cand p2-5)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p3-5)
                      (and
                        (or
                          (and (at-depends-on ?part p3-5) (at-given ?cand p3-5))
                          (and (not (at-depends-on ?part p3-5)) (at p3-5)))))
                    (not (at-given ?cand p3-5))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p3-5)
                      (and
                        (or
                          (and (at-depends-on ?part p4-5) (at-given ?cand p4-5))
                          (and (not (at-depends-on ?part p4-5)) (at p4-5)))))
                    (at-given ?cand p3-5)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p4-5)
                      (and
                        (or
                          (and (at-depends-on ?part p4-5) (at-given ?cand p4-5))
                          (and (not (at-depends-on ?part p4-5)) (at p4-5)))))
                    (not (at-given ?cand p4-5))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p4-5)
                      (and
                        (or
                          (and (at-depends-on ?part p5-5) (at-given ?cand p5-5))
                          (and (not (at-depends-on ?part p5-5)) (at p5-5)))))
                    (at-given ?cand p4-5)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p5-5)
                      (and
                        (or
                          (and (at-depends-on ?part p5-5) (at-given ?cand p5-5))
                          (and (not (at-depends-on ?part p5-5)) (at p5-5)))))
                    (not (at-given ?cand p5-5))))))

  (:action move-right
    :parameters ()
    :precondition (and (ok) (free-right) (not (possibly-not-free-right)))
    :effect (and
                (not (ok))
                (when (and (at p1-1)) (and (at p2-1) (not (at p1-1))))
                (when (and (at p2-1)) (and (at p3-1) (not (at p2-1))))
                (when (and (at p3-1)) (and (at p4-1) (not (at p3-1))))
                (when (and (at p4-1)) (and (at p5-1) (not (at p4-1))))
                (when (and (at p1-3)) (and (at p2-3) (not (at p1-3))))
                (when (and (at p2-3)) (and (at p3-3) (not (at p2-3))))
                (when (and (at p3-3)) (and (at p4-3) (not (at p3-3))))
                (when (and (at p4-3)) (and (at p5-3) (not (at p4-3))))
                (when (and (at p1-5)) (and (at p2-5) (not (at p1-5))))
                (when (and (at p2-5)) (and (at p3-5) (not (at p2-5))))
                (when (and (at p3-5)) (and (at p4-5) (not (at p3-5))))
                (when (and (at p4-5)) (and (at p5-5) (not (at p4-5))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p2-1)
                      (and
                        (or
                          (and (at-depends-on ?part p1-1) (at-given ?cand p1-1))
                          (and (not (at-depends-on ?part p1-1)) (at p1-1)))))
                    (at-given ?cand p2-1)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p1-1)
                      (and
                        (or
                          (and (at-depends-on ?part p1-1) (at-given ?cand p1-1))
                          (and (not (at-depends-on ?part p1-1)) (at p1-1)))))
                    (not (at-given ?cand p1-1))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p3-1)
                      (and
                        (or
                          (and (at-depends-on ?part p2-1) (at-given ?cand p2-1))
                          (and (not (at-depends-on ?part p2-1)) (at p2-1)))))
                    (at-given ?cand p3-1)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p2-1)
                      (and
                        (or
                          (and (at-depends-on ?part p2-1) (at-given ?cand p2-1))
                          (and (not (at-depends-on ?part p2-1)) (at p2-1)))))
                    (not (at-given ?cand p2-1))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p4-1)
                      (and
                        (or
                          (and (at-depends-on ?part p3-1) (at-given ?cand p3-1))
                          (and (not (at-depends-on ?part p3-1)) (at p3-1)))))
                    (at-given ?cand p4-1)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p3-1)
                      (and
                        (or
                          (and (at-depends-on ?part p3-1) (at-given ?cand p3-1))
                          (and (not (at-depends-on ?part p3-1)) (at p3-1)))))
                    (not (at-given ?cand p3-1))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p5-1)
                      (and
                        (or
                          (and (at-depends-on ?part p4-1) (at-given ?cand p4-1))
                          (and (not (at-depends-on ?part p4-1)) (at p4-1)))))
                    (at-given ?cand p5-1)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p4-1)
                      (and
                        (or
                          (and (at-depends-on ?part p4-1) (at-given ?cand p4-1))
                          (and (not (at-depends-on ?part p4-1)) (at p4-1)))))
                    (not (at-given ?cand p4-1))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p2-3)
                      (and
                        (or
                          (and (at-depends-on ?part p1-3) (at-given ?cand p1-3))
                          (and (not (at-depends-on ?part p1-3)) (at p1-3)))))
                    (at-given ?cand p2-3)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p1-3)
                      (and
                        (or
                          (and (at-depends-on ?part p1-3) (at-given ?cand p1-3))
                          (and (not (at-depends-on ?part p1-3)) (at p1-3)))))
                    (not (at-given ?cand p1-3))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p3-3)
                      (and
                        (or
                          (and (at-depends-on ?part p2-3) (at-given ?cand p2-3))
                          (and (not (at-depends-on ?part p2-3)) (at p2-3)))))
                    (at-given ?cand p3-3)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p2-3)
                      (and
                        (or
                          (and (at-depends-on ?part p2-3) (at-given ?cand p2-3))
                          (and (not (at-depends-on ?part p2-3)) (at p2-3)))))
                    (not (at-given ?cand p2-3))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p4-3)
                      (and
                        (or
                          (and (at-depends-on ?part p3-3) (at-given ?cand p3-3))
                          (and (not (at-depends-on ?part p3-3)) (at p3-3)))))
                    (at-given ?cand p4-3)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p3-3)
                      (and
                        (or
                          (and (at-depends-on ?part p3-3) (at-given ?cand p3-3))
                          (and (not (at-depends-on ?part p3-3)) (at p3-3)))))
                    (not (at-given ?cand p3-3))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p5-3)
                      (and
                        (or
                          (and (at-depends-on ?part p4-3) (at-given ?cand p4-3))
                          (and (not (at-depends-on ?part p4-3)) (at p4-3)))))
                    (at-given ?cand p5-3)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p4-3)
                      (and
                        (or
                          (and (at-depends-on ?part p4-3) (at-given ?cand p4-3))
                          (and (not (at-depends-on ?part p4-3)) (at p4-3)))))
                    (not (at-given ?cand p4-3))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p2-5)
                      (and
                        (or
                          (and (at-depends-on ?part p1-5) (at-given ?cand p1-5))
                          (and (not (at-depends-on ?part p1-5)) (at p1-5)))))
                    (at-given ?cand p2-5)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p1-5)
                      (and
                        (or
                          (and (at-depends-on ?part p1-5) (at-given ?cand p1-5))
                          (and (not (at-depends-on ?part p1-5)) (at p1-5)))))
                    (not (at-given ?cand p1-5))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p3-5)
                      (and
                        (or
                          (and (at-depends-on ?part p2-5) (at-given ?cand p2-5))
                          (and (not (at-depends-on ?part p2-5)) (at p2-5)))))
                    (at-given ?cand p3-5)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p2-5)
                      (and
                        (or
                          (and (at-depends-on ?part p2-5) (at-given ?cand p2-5))
                          (and (not (at-depends-on ?part p2-5)) (at p2-5)))))
                    (not (at-given ?cand p2-5))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p4-5)
                      (and
                        (or
                          (and (at-depends-on ?part p3-5) (at-given ?cand p3-5))
                          (and (not (at-depends-on ?part p3-5)) (at p3-5)))))
                    (at-given ?cand p4-5)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p3-5)
                      (and
                        (or
                          (and (at-depends-on ?part p3-5) (at-given ?cand p3-5))
                          (and (not (at-depends-on ?part p3-5)) (at p3-5)))))
                    (not (at-given ?cand p3-5))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p5-5)
                      (and
                        (or
                          (and (at-depends-on ?part p4-5) (at-given ?cand p4-5))
                          (and (not (at-depends-on ?part p4-5)) (at p4-5)))))
                    (at-given ?cand p5-5)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (at-depends-on ?part p4-5)
                      (and
                        (or
                          (and (at-depends-on ?part p4-5) (at-given ?cand p4-5))
                          (and (not (at-depends-on ?part p4-5)) (at p4-5)))))
                    (not (at-given ?cand p4-5))))))

  (:action checking
    :parameters ()
    :effect (and
                (ok)
                (when (and (not (ok)) (at p2-1))
                  (and (free-left) (free-right) (not (free-up)) (not (free-down))))
                (when (and (not (ok)) (at p3-1))
                  (and (free-left) (free-right) (not (free-up)) (not (free-down))))
                (when (and (not (ok)) (at p4-1))
                  (and (free-left) (free-right) (not (free-up)) (not (free-down))))
                (when (and (not (ok)) (at p2-3))
                  (and (free-left) (free-right) (not (free-up)) (not (free-down))))
                (when (and (not (ok)) (at p3-3))
                  (and (free-left) (free-right) (not (free-up)) (not (free-down))))
                (when (and (not (ok)) (at p4-3))
                  (and (free-left) (free-right) (not (free-up)) (not (free-down))))
                (when (and (not (ok)) (at p2-5))
                  (and (free-left) (free-right) (not (free-up)) (not (free-down))))
                (when (and (not (ok)) (at p3-5))
                  (and (free-left) (free-right) (not (free-up)) (not (free-down))))
                (when (and (not (ok)) (at p4-5))
                  (and (free-left) (free-right) (not (free-up)) (not (free-down))))
                (when (and (not (ok)) (at p1-2))
                  (and (free-up) (free-down) (not (free-left)) (not (free-right))))
                (when (and (not (ok)) (at p5-2))
                  (and (free-up) (free-down) (not (free-left)) (not (free-right))))
                (when (and (not (ok)) (at p1-3))
                  (and (free-up) (not (free-left)) (free-down) (free-right)))
                (when (and (not (ok)) (at p5-3))
                  (and (free-up) (not (free-right)) (free-down) (free-left)))
                (when (and (not (ok)) (at p1-4))
                  (and (free-up) (free-down) (not (free-left)) (not (free-right))))
                (when (and (not (ok)) (at p5-4))
                  (and (free-up) (free-down) (not (free-left)) (not (free-right))))
                (when (and (not (ok)) (at p1-1))
                  (and (free-up) (free-right) (not (free-down)) (not (free-left))))
                (when (and (not (ok)) (at p5-1))
                  (and (free-up) (free-left) (not (free-down)) (not (free-right))))
                (when (and (not (ok)) (at p1-5))
                  (and (free-down) (free-right) (not (free-up)) (not (free-left))))
                (when (and (not (ok)) (at p5-5))
                  (and (free-down) (free-left) (not (free-up)) (not (free-right))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-left-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p2-1) (at-given ?cand p2-1))
                          (and (not (at-depends-on ?part p2-1)) (at p2-1)))))
                    (free-left-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-right-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p2-1) (at-given ?cand p2-1))
                          (and (not (at-depends-on ?part p2-1)) (at p2-1)))))
                    (free-right-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-up-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p2-1) (at-given ?cand p2-1))
                          (and (not (at-depends-on ?part p2-1)) (at p2-1)))))
                    (not (free-up-given ?cand))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-down-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p2-1) (at-given ?cand p2-1))
                          (and (not (at-depends-on ?part p2-1)) (at p2-1)))))
                    (not (free-down-given ?cand))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-left-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p3-1) (at-given ?cand p3-1))
                          (and (not (at-depends-on ?part p3-1)) (at p3-1)))))
                    (free-left-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-right-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p3-1) (at-given ?cand p3-1))
                          (and (not (at-depends-on ?part p3-1)) (at p3-1)))))
                    (free-right-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-up-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p3-1) (at-given ?cand p3-1))
                          (and (not (at-depends-on ?part p3-1)) (at p3-1)))))
                    (not (free-up-given ?cand))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-down-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p3-1) (at-given ?cand p3-1))
                          (and (not (at-depends-on ?part p3-1)) (at p3-1)))))
                    (not (free-down-given ?cand))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-left-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p4-1) (at-given ?cand p4-1))
                          (and (not (at-depends-on ?part p4-1)) (at p4-1)))))
                    (free-left-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-right-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p4-1) (at-given ?cand p4-1))
                          (and (not (at-depends-on ?part p4-1)) (at p4-1)))))
                    (free-right-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-up-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p4-1) (at-given ?cand p4-1))
                          (and (not (at-depends-on ?part p4-1)) (at p4-1)))))
                    (not (free-up-given ?cand))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-down-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p4-1) (at-given ?cand p4-1))
                          (and (not (at-depends-on ?part p4-1)) (at p4-1)))))
                    (not (free-down-given ?cand))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-left-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p2-3) (at-given ?cand p2-3))
                          (and (not (at-depends-on ?part p2-3)) (at p2-3)))))
                    (free-left-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-right-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p2-3) (at-given ?cand p2-3))
                          (and (not (at-depends-on ?part p2-3)) (at p2-3)))))
                    (free-right-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-up-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p2-3) (at-given ?cand p2-3))
                          (and (not (at-depends-on ?part p2-3)) (at p2-3)))))
                    (not (free-up-given ?cand))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-down-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p2-3) (at-given ?cand p2-3))
                          (and (not (at-depends-on ?part p2-3)) (at p2-3)))))
                    (not (free-down-given ?cand))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-left-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p3-3) (at-given ?cand p3-3))
                          (and (not (at-depends-on ?part p3-3)) (at p3-3)))))
                    (free-left-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-right-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p3-3) (at-given ?cand p3-3))
                          (and (not (at-depends-on ?part p3-3)) (at p3-3)))))
                    (free-right-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-up-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p3-3) (at-given ?cand p3-3))
                          (and (not (at-depends-on ?part p3-3)) (at p3-3)))))
                    (not (free-up-given ?cand))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-down-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p3-3) (at-given ?cand p3-3))
                          (and (not (at-depends-on ?part p3-3)) (at p3-3)))))
                    (not (free-down-given ?cand))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-left-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p4-3) (at-given ?cand p4-3))
                          (and (not (at-depends-on ?part p4-3)) (at p4-3)))))
                    (free-left-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-right-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p4-3) (at-given ?cand p4-3))
                          (and (not (at-depends-on ?part p4-3)) (at p4-3)))))
                    (free-right-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-up-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p4-3) (at-given ?cand p4-3))
                          (and (not (at-depends-on ?part p4-3)) (at p4-3)))))
                    (not (free-up-given ?cand))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-down-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p4-3) (at-given ?cand p4-3))
                          (and (not (at-depends-on ?part p4-3)) (at p4-3)))))
                    (not (free-down-given ?cand))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-left-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p2-5) (at-given ?cand p2-5))
                          (and (not (at-depends-on ?part p2-5)) (at p2-5)))))
                    (free-left-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-right-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p2-5) (at-given ?cand p2-5))
                          (and (not (at-depends-on ?part p2-5)) (at p2-5)))))
                    (free-right-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-up-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p2-5) (at-given ?cand p2-5))
                          (and (not (at-depends-on ?part p2-5)) (at p2-5)))))
                    (not (free-up-given ?cand))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-down-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p2-5) (at-given ?cand p2-5))
                          (and (not (at-depends-on ?part p2-5)) (at p2-5)))))
                    (not (free-down-given ?cand))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-left-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p3-5) (at-given ?cand p3-5))
                          (and (not (at-depends-on ?part p3-5)) (at p3-5)))))
                    (free-left-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-right-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p3-5) (at-given ?cand p3-5))
                          (and (not (at-depends-on ?part p3-5)) (at p3-5)))))
                    (free-right-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-up-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p3-5) (at-given ?cand p3-5))
                          (and (not (at-depends-on ?part p3-5)) (at p3-5)))))
                    (not (free-up-given ?cand))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-down-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p3-5) (at-given ?cand p3-5))
                          (and (not (at-depends-on ?part p3-5)) (at p3-5)))))
                    (not (free-down-given ?cand))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-left-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p4-5) (at-given ?cand p4-5))
                          (and (not (at-depends-on ?part p4-5)) (at p4-5)))))
                    (free-left-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-right-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p4-5) (at-given ?cand p4-5))
                          (and (not (at-depends-on ?part p4-5)) (at p4-5)))))
                    (free-right-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-up-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p4-5) (at-given ?cand p4-5))
                          (and (not (at-depends-on ?part p4-5)) (at p4-5)))))
                    (not (free-up-given ?cand))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-down-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p4-5) (at-given ?cand p4-5))
                          (and (not (at-depends-on ?part p4-5)) (at p4-5)))))
                    (not (free-down-given ?cand))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-up-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p1-2) (at-given ?cand p1-2))
                          (and (not (at-depends-on ?part p1-2)) (at p1-2)))))
                    (free-up-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-down-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p1-2) (at-given ?cand p1-2))
                          (and (not (at-depends-on ?part p1-2)) (at p1-2)))))
                    (free-down-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-left-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p1-2) (at-given ?cand p1-2))
                          (and (not (at-depends-on ?part p1-2)) (at p1-2)))))
                    (not (free-left-given ?cand))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-right-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p1-2) (at-given ?cand p1-2))
                          (and (not (at-depends-on ?part p1-2)) (at p1-2)))))
                    (not (free-right-given ?cand))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-up-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p5-2) (at-given ?cand p5-2))
                          (and (not (at-depends-on ?part p5-2)) (at p5-2)))))
                    (free-up-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-down-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p5-2) (at-given ?cand p5-2))
                          (and (not (at-depends-on ?part p5-2)) (at p5-2)))))
                    (free-down-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-left-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p5-2) (at-given ?cand p5-2))
                          (and (not (at-depends-on ?part p5-2)) (at p5-2)))))
                    (not (free-left-given ?cand))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-right-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p5-2) (at-given ?cand p5-2))
                          (and (not (at-depends-on ?part p5-2)) (at p5-2)))))
                    (not (free-right-given ?cand))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-up-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p1-3) (at-given ?cand p1-3))
                          (and (not (at-depends-on ?part p1-3)) (at p1-3)))))
                    (free-up-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-left-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p1-3) (at-given ?cand p1-3))
                          (and (not (at-depends-on ?part p1-3)) (at p1-3)))))
                    (not (free-left-given ?cand))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-down-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p1-3) (at-given ?cand p1-3))
                          (and (not (at-depends-on ?part p1-3)) (at p1-3)))))
                    (free-down-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-right-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p1-3) (at-given ?cand p1-3))
                          (and (not (at-depends-on ?part p1-3)) (at p1-3)))))
                    (free-right-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-up-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p5-3) (at-given ?cand p5-3))
                          (and (not (at-depends-on ?part p5-3)) (at p5-3)))))
                    (free-up-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-right-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p5-3) (at-given ?cand p5-3))
                          (and (not (at-depends-on ?part p5-3)) (at p5-3)))))
                    (not (free-right-given ?cand))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-down-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p5-3) (at-given ?cand p5-3))
                          (and (not (at-depends-on ?part p5-3)) (at p5-3)))))
                    (free-down-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-left-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p5-3) (at-given ?cand p5-3))
                          (and (not (at-depends-on ?part p5-3)) (at p5-3)))))
                    (free-left-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-up-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p1-4) (at-given ?cand p1-4))
                          (and (not (at-depends-on ?part p1-4)) (at p1-4)))))
                    (free-up-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-down-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p1-4) (at-given ?cand p1-4))
                          (and (not (at-depends-on ?part p1-4)) (at p1-4)))))
                    (free-down-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-left-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p1-4) (at-given ?cand p1-4))
                          (and (not (at-depends-on ?part p1-4)) (at p1-4)))))
                    (not (free-left-given ?cand))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-right-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p1-4) (at-given ?cand p1-4))
                          (and (not (at-depends-on ?part p1-4)) (at p1-4)))))
                    (not (free-right-given ?cand))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-up-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p5-4) (at-given ?cand p5-4))
                          (and (not (at-depends-on ?part p5-4)) (at p5-4)))))
                    (free-up-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-down-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p5-4) (at-given ?cand p5-4))
                          (and (not (at-depends-on ?part p5-4)) (at p5-4)))))
                    (free-down-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-left-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p5-4) (at-given ?cand p5-4))
                          (and (not (at-depends-on ?part p5-4)) (at p5-4)))))
                    (not (free-left-given ?cand))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-right-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p5-4) (at-given ?cand p5-4))
                          (and (not (at-depends-on ?part p5-4)) (at p5-4)))))
                    (not (free-right-given ?cand))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-up-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p1-1) (at-given ?cand p1-1))
                          (and (not (at-depends-on ?part p1-1)) (at p1-1)))))
                    (free-up-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-right-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p1-1) (at-given ?cand p1-1))
                          (and (not (at-depends-on ?part p1-1)) (at p1-1)))))
                    (free-right-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-down-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p1-1) (at-given ?cand p1-1))
                          (and (not (at-depends-on ?part p1-1)) (at p1-1)))))
                    (not (free-down-given ?cand))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-left-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p1-1) (at-given ?cand p1-1))
                          (and (not (at-depends-on ?part p1-1)) (at p1-1)))))
                    (not (free-left-given ?cand))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-up-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p5-1) (at-given ?cand p5-1))
                          (and (not (at-depends-on ?part p5-1)) (at p5-1)))))
                    (free-up-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-left-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p5-1) (at-given ?cand p5-1))
                          (and (not (at-depends-on ?part p5-1)) (at p5-1)))))
                    (free-left-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-down-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p5-1) (at-given ?cand p5-1))
                          (and (not (at-depends-on ?part p5-1)) (at p5-1)))))
                    (not (free-down-given ?cand))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-right-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p5-1) (at-given ?cand p5-1))
                          (and (not (at-depends-on ?part p5-1)) (at p5-1)))))
                    (not (free-right-given ?cand))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-down-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p1-5) (at-given ?cand p1-5))
                          (and (not (at-depends-on ?part p1-5)) (at p1-5)))))
                    (free-down-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-right-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p1-5) (at-given ?cand p1-5))
                          (and (not (at-depends-on ?part p1-5)) (at p1-5)))))
                    (free-right-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-up-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p1-5) (at-given ?cand p1-5))
                          (and (not (at-depends-on ?part p1-5)) (at p1-5)))))
                    (not (free-up-given ?cand))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-left-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p1-5) (at-given ?cand p1-5))
                          (and (not (at-depends-on ?part p1-5)) (at p1-5)))))
                    (not (free-left-given ?cand))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-down-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p5-5) (at-given ?cand p5-5))
                          (and (not (at-depends-on ?part p5-5)) (at p5-5)))))
                    (free-down-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-left-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p5-5) (at-given ?cand p5-5))
                          (and (not (at-depends-on ?part p5-5)) (at p5-5)))))
                    (free-left-given ?cand)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-up-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p5-5) (at-given ?cand p5-5))
                          (and (not (at-depends-on ?part p5-5)) (at p5-5)))))
                    (not (free-up-given ?cand))))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (free-right-depends-on ?part)
                      (and
                        (not (ok))
                        (or
                          (and (at-depends-on ?part p5-5) (at-given ?cand p5-5))
                          (and (not (at-depends-on ?part p5-5)) (at p5-5)))))
                    (not (free-right-given ?cand)))))))
