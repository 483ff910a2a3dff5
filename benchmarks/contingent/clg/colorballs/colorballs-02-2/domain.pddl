; Converted by `portal import contingent` from bonetblai/cp2fsc-and-replanner at 87bdf04: benchmarks/replanner/CLG/colorballs/colorballs-02-2/d.pddl and benchmarks/replanner/CLG/colorballs/colorballs-02-2/p.pddl.
; Knowledge rule (docs/MODELLING.md, 'Contingent benchmarks'): a precondition or goal literal (P ...)
; on an uncertain predicate also needs (not (possibly-not-P ...)): no candidate left says otherwise.
; P-given is P in each candidate's worlds; a sensing action rules out the candidates it contradicts.
(define (domain colorballs)
  (:requirements
    :typing
    :negative-preconditions
    :disjunctive-preconditions
    :existential-preconditions
    :universal-preconditions
    :conditional-effects
    :derived-predicates)

  (:types pos obj col gar entity candidate)

  (:predicates
    (color ?o - object ?c - object)
    (trashed ?o - object)
    (garbage-color ?t - object ?c - object)
    (garbage-at ?t - object ?p - object)
    (adj ?i - object ?j - object)
    (at ?i - object)
    (holding ?o - object)
    (obj-at ?o - object ?i - object)
    (ruled-out ?cand - candidate)
    (candidate-of ?cand - candidate ?part - entity)
    (color-given ?cand - candidate ?a0 - object ?a1 - object)
    (color-depends-on ?part - entity ?a0 - object ?a1 - object)
    (obj-at-given ?cand - candidate ?a0 - object ?a1 - object)
    (obj-at-depends-on ?part - entity ?a0 - object ?a1 - object)
    (obj-at-settled ?a0 - object ?a1 - object)
    (possibly-not-color ?a0 - object ?a1 - object)
    (possibly-not-obj-at ?a0 - object ?a1 - object))

  (:derived (possibly-not-color ?a0 - object ?a1 - object)
    (exists (?cand - candidate ?part - entity)
      (and
        (candidate-of ?cand ?part)
        (color-depends-on ?part ?a0 ?a1)
        (not (ruled-out ?cand))
        (not (color-given ?cand ?a0 ?a1)))))

  (:derived (possibly-not-obj-at ?a0 - object ?a1 - object)
    (exists (?cand - candidate ?part - entity)
      (and
        (candidate-of ?cand ?part)
        (obj-at-depends-on ?part ?a0 ?a1)
        (not (ruled-out ?cand))
        (not (obj-at-given ?cand ?a0 ?a1))
        (not (obj-at-settled ?a0 ?a1)))))

  (:action observe-color
    :parameters (?c - col ?o - obj)
    :precondition (and (holding ?o))
    :effect (and
                (forall (?cand - candidate ?part - entity)
                  (and
                    (when
                      (and
                        (candidate-of ?cand ?part)
                        (color-depends-on ?part ?o ?c)
                        (color ?o ?c)
                        (not (color-given ?cand ?o ?c)))
                      (ruled-out ?cand))
                    (when
                      (and
                        (candidate-of ?cand ?part)
                        (color-depends-on ?part ?o ?c)
                        (not (color ?o ?c))
                        (color-given ?cand ?o ?c))
                      (ruled-out ?cand))))))

  (:action observe-ball
    :parameters (?pos - pos ?o - obj)
    :precondition (and (at ?pos))
    :effect (and
                (forall (?cand - candidate ?part - entity)
                  (and
                    (when
                      (and
                        (candidate-of ?cand ?part)
                        (obj-at-depends-on ?part ?o ?pos)
                        (not (obj-at-settled ?o ?pos))
                        (obj-at ?o ?pos)
                        (not (obj-at-given ?cand ?o ?pos)))
                      (ruled-out ?cand))
                    (when
                      (and
                        (candidate-of ?cand ?part)
                        (obj-at-depends-on ?part ?o ?pos)
                        (not (obj-at-settled ?o ?pos))
                        (not (obj-at ?o ?pos))
                        (obj-at-given ?cand ?o ?pos))
                      (ruled-out ?cand))))))

  (:action move
    :parameters (?i - pos ?j - pos)
    :precondition (and (adj ?i ?j) (at ?i))
    :effect (and (not (at ?i)) (at ?j)))

  (:action pickup
    :parameters (?o - obj ?i - pos)
    :precondition (and (at ?i) (obj-at ?o ?i) (not (possibly-not-obj-at ?o ?i)))
    :effect (and (holding ?o) (not (obj-at ?o ?i)) (obj-at-settled ?o ?i)))

  (:action trash
    :parameters (?o - obj ?c - col ?t - gar ?p - pos)
    :precondition (and
                      (color ?o ?c)
                      (holding ?o)
                      (garbage-at ?t ?p)
                      (at ?p)
                      (not (possibly-not-color ?o ?c)))
    :effect (and (when (garbage-color ?t ?c) (trashed ?o)))))
