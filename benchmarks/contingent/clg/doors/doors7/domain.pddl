; Converted by `portal import contingent` from bonetblai/cp2fsc-and-replanner at 87bdf04: benchmarks/replanner/CLG/doors/doors7/d.pddl and benchmarks/replanner/CLG/doors/doors7/p.pddl.
; Knowledge rule (docs/MODELLING.md, 'Contingent benchmarks'): a precondition or goal literal (P ...)
; on an uncertain predicate also needs (not (possibly-not-P ...)): no candidate left says otherwise.
; P-given is P in each candidate's worlds; a sensing action rules out the candidates it contradicts.
(define (domain doors)
  (:requirements
    :typing
    :negative-preconditions
    :disjunctive-preconditions
    :existential-preconditions
    :universal-preconditions
    :conditional-effects
    :derived-predicates)

  (:types pos entity candidate)

  (:predicates
    (adj ?i - object ?j - object)
    (at ?i - object)
    (opened ?i - object)
    (ruled-out ?cand - candidate)
    (candidate-of ?cand - candidate ?part - entity)
    (opened-given ?cand - candidate ?a0 - object)
    (opened-depends-on ?part - entity ?a0 - object)
    (possibly-not-opened ?a0 - object))

  (:derived (possibly-not-opened ?a0 - object)
    (exists (?cand - candidate ?part - entity)
      (and
        (candidate-of ?cand ?part)
        (opened-depends-on ?part ?a0)
        (not (ruled-out ?cand))
        (not (opened-given ?cand ?a0)))))

  (:action sense-door
    :parameters (?i - pos ?j - pos)
    :precondition (and (at ?i) (adj ?i ?j))
    :effect (and
                (forall (?cand - candidate ?part - entity)
                  (and
                    (when
                      (and
                        (candidate-of ?cand ?part)
                        (opened-depends-on ?part ?j)
                        (opened ?j)
                        (not (opened-given ?cand ?j)))
                      (ruled-out ?cand))
                    (when
                      (and
                        (candidate-of ?cand ?part)
                        (opened-depends-on ?part ?j)
                        (not (opened ?j))
                        (opened-given ?cand ?j))
                      (ruled-out ?cand))))))

  (:action move
    :parameters (?i - pos ?j - pos)
    :precondition (and (adj ?i ?j) (at ?i) (opened ?j) (not (possibly-not-opened ?j)))
    :effect (and (not (at ?i)) (at ?j))))
