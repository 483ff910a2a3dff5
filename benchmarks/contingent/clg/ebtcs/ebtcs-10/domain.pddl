; Converted by `portal import contingent` from bonetblai/cp2fsc-and-replanner at 87bdf04: benchmarks/replanner/CLG/ebtcs/ebtcs-10/d.pddl and benchmarks/replanner/CLG/ebtcs/ebtcs-10/p.pddl.
; Knowledge rule (docs/MODELLING.md, 'Contingent benchmarks'): a precondition or goal literal (P ...)
; on an uncertain predicate also needs (not (possibly-not-P ...)): no candidate left says otherwise.
; P-given is P in each candidate's worlds; a sensing action rules out the candidates it contradicts.
(define (domain btcs)
  (:requirements
    :typing
    :negative-preconditions
    :disjunctive-preconditions
    :existential-preconditions
    :universal-preconditions
    :conditional-effects
    :derived-predicates)

  (:types package bomb toilet entity candidate)

  (:predicates
    (in ?p - package ?b - bomb)
    (defused ?b - bomb)
    (nclog ?toilet - toilet)
    (ruled-out ?cand - candidate)
    (candidate-of ?cand - candidate ?part - entity)
    (in-given ?cand - candidate ?a0 - package ?a1 - bomb)
    (in-depends-on ?part - entity ?a0 - package ?a1 - bomb)
    (possibly-not-in ?a0 - package ?a1 - bomb))

  (:derived (possibly-not-in ?a0 - package ?a1 - bomb)
    (exists (?cand - candidate ?part - entity)
      (and
        (candidate-of ?cand ?part)
        (in-depends-on ?part ?a0 ?a1)
        (not (ruled-out ?cand))
        (not (in-given ?cand ?a0 ?a1)))))

  (:action sensep
    :parameters (?p - package ?b - bomb)
    :effect (and
                (forall (?cand - candidate ?part - entity)
                  (and
                    (when
                      (and
                        (candidate-of ?cand ?part)
                        (in-depends-on ?part ?p ?b)
                        (in ?p ?b)
                        (not (in-given ?cand ?p ?b)))
                      (ruled-out ?cand))
                    (when
                      (and
                        (candidate-of ?cand ?part)
                        (in-depends-on ?part ?p ?b)
                        (not (in ?p ?b))
                        (in-given ?cand ?p ?b))
                      (ruled-out ?cand))))))

  (:action dunk
    :parameters (?p - package ?b - bomb ?t - toilet)
    :precondition (and (nclog ?t) (in ?p ?b) (not (possibly-not-in ?p ?b)))
    :effect (and (defused ?b) (not (nclog ?t))))

  (:action flush
    :parameters (?t - toilet)
    :effect (and (nclog ?t))))
