; Converted by `portal import contingent` from aiplan4eu/up-cpor at 4776479: Tests/blocks3/d.pddl and Tests/blocks3/p.pddl.
; Knowledge rule (docs/MODELLING.md, 'Contingent benchmarks'): a precondition or goal literal (P ...)
; on an uncertain predicate also needs (not (possibly-not-P ...)): no candidate left says otherwise.
; P-given is P in each candidate's worlds; a sensing action rules out the candidates it contradicts.
(define (domain blocksworld)
  (:requirements
    :typing
    :negative-preconditions
    :disjunctive-preconditions
    :existential-preconditions
    :universal-preconditions
    :conditional-effects
    :derived-predicates)

  (:types block entity candidate)

  (:predicates
    (clear ?x - block)
    (on-table ?x - block)
    (on ?x - block ?y - block)
    (same ?x - block ?y - block)
    (ruled-out ?cand - candidate)
    (candidate-of ?cand - candidate ?part - entity)
    (clear-given ?cand - candidate ?a0 - block)
    (clear-depends-on ?part - entity ?a0 - block)
    (clear-settled ?a0 - block)
    (on-given ?cand - candidate ?a0 - block ?a1 - block)
    (on-depends-on ?part - entity ?a0 - block ?a1 - block)
    (on-settled ?a0 - block ?a1 - block)
    (on-table-given ?cand - candidate ?a0 - block)
    (on-table-depends-on ?part - entity ?a0 - block)
    (on-table-settled ?a0 - block)
    (possibly-not-clear ?a0 - block)
    (possibly-not-on ?a0 - block ?a1 - block)
    (possibly-not-on-table ?a0 - block))

  (:derived (possibly-not-clear ?a0 - block)
    (exists (?cand - candidate ?part - entity)
      (and
        (candidate-of ?cand ?part)
        (clear-depends-on ?part ?a0)
        (not (ruled-out ?cand))
        (not (clear-given ?cand ?a0))
        (not (clear-settled ?a0)))))

  (:derived (possibly-not-on ?a0 - block ?a1 - block)
    (exists (?cand - candidate ?part - entity)
      (and
        (candidate-of ?cand ?part)
        (on-depends-on ?part ?a0 ?a1)
        (not (ruled-out ?cand))
        (not (on-given ?cand ?a0 ?a1))
        (not (on-settled ?a0 ?a1)))))

  (:derived (possibly-not-on-table ?a0 - block)
    (exists (?cand - candidate ?part - entity)
      (and
        (candidate-of ?cand ?part)
        (on-table-depends-on ?part ?a0)
        (not (ruled-out ?cand))
        (not (on-table-given ?cand ?a0))
        (not (on-table-settled ?a0)))))

  (:action senseon
    :parameters (?b1 - block ?b2 - block)
    :effect (and
                (forall (?cand - candidate ?part - entity)
                  (and
                    (when
                      (and
                        (candidate-of ?cand ?part)
                        (on-depends-on ?part ?b1 ?b2)
                        (not (on-settled ?b1 ?b2))
                        (on ?b1 ?b2)
                        (not (on-given ?cand ?b1 ?b2)))
                      (ruled-out ?cand))
                    (when
                      (and
                        (candidate-of ?cand ?part)
                        (on-depends-on ?part ?b1 ?b2)
                        (not (on-settled ?b1 ?b2))
                        (not (on ?b1 ?b2))
                        (on-given ?cand ?b1 ?b2))
                      (ruled-out ?cand))))))

  (:action senseclear
    :parameters (?b1 - block)
    :effect (and
                (forall (?cand - candidate ?part - entity)
                  (and
                    (when
                      (and
                        (candidate-of ?cand ?part)
                        (clear-depends-on ?part ?b1)
                        (not (clear-settled ?b1))
                        (clear ?b1)
                        (not (clear-given ?cand ?b1)))
                      (ruled-out ?cand))
                    (when
                      (and
                        (candidate-of ?cand ?part)
                        (clear-depends-on ?part ?b1)
                        (not (clear-settled ?b1))
                        (not (clear ?b1))
                        (clear-given ?cand ?b1))
                      (ruled-out ?cand))))))

  (:action senseontable
    :parameters (?b1 - block)
    :effect (and
                (forall (?cand - candidate ?part - entity)
                  (and
                    (when
                      (and
                        (candidate-of ?cand ?part)
                        (on-table-depends-on ?part ?b1)
                        (not (on-table-settled ?b1))
                        (on-table ?b1)
                        (not (on-table-given ?cand ?b1)))
                      (ruled-out ?cand))
                    (when
                      (and
                        (candidate-of ?cand ?part)
                        (on-table-depends-on ?part ?b1)
                        (not (on-table-settled ?b1))
                        (not (on-table ?b1))
                        (on-table-given ?cand ?b1))
                      (ruled-out ?cand))))))

  (:action move-b-to-b
    :parameters (?bm - block ?bf - block ?bt - block)
    :precondition (and
                      (clear ?bm)
                      (clear ?bt)
                      (on ?bm ?bf)
                      (not (same ?bm ?bt))
                      (not (possibly-not-clear ?bm))
                      (not (possibly-not-clear ?bt))
                      (not (possibly-not-on ?bm ?bf)))
    :effect (and
                (not (clear ?bt))
                (not (on ?bm ?bf))
                (on ?bm ?bt)
                (clear ?bf)
                (clear-settled ?bt)
                (on-settled ?bm ?bf)
                (on-settled ?bm ?bt)
                (clear-settled ?bf)))

  (:action move-to-t
    :parameters (?b - block ?bf - block)
    :precondition (and
                      (clear ?b)
                      (on ?b ?bf)
                      (not (possibly-not-clear ?b))
                      (not (possibly-not-on ?b ?bf)))
    :effect (and
                (on-table ?b)
                (not (on ?b ?bf))
                (clear ?bf)
                (on-table-settled ?b)
                (on-settled ?b ?bf)
                (clear-settled ?bf)))

  (:action move-t-to-b
    :parameters (?bm - block ?bt - block)
    :precondition (and
                      (clear ?bm)
                      (clear ?bt)
                      (on-table ?bm)
                      (not (same ?bm ?bt))
                      (not (possibly-not-clear ?bm))
                      (not (possibly-not-clear ?bt))
                      (not (possibly-not-on-table ?bm)))
    :effect (and
                (not (clear ?bt))
                (not (on-table ?bm))
                (on ?bm ?bt)
                (clear-settled ?bt)
                (on-table-settled ?bm)
                (on-settled ?bm ?bt))))
