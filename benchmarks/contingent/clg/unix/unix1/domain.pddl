; Converted by `portal import contingent` from bonetblai/cp2fsc-and-replanner at 87bdf04: benchmarks/replanner/CLG/unix/unix1/d.pddl and benchmarks/replanner/CLG/unix/unix1/p.pddl.
; Knowledge rule (docs/MODELLING.md, 'Contingent benchmarks'): a precondition or goal literal (P ...)
; on an uncertain predicate also needs (not (possibly-not-P ...)): no candidate left says otherwise.
; P-given is P in each candidate's worlds; a sensing action rules out the candidates it contradicts.
(define (domain unix)
  (:requirements
    :typing
    :negative-preconditions
    :disjunctive-preconditions
    :existential-preconditions
    :universal-preconditions
    :conditional-effects
    :derived-predicates)

  (:types file dir entity candidate)

  (:predicates
    (file-in-dir ?file - file ?dir - dir)
    (sub-dir ?par-dir - dir ?child-dir - dir)
    (is-cur-dir ?d - dir)
    (ruled-out ?cand - candidate)
    (candidate-of ?cand - candidate ?part - entity)
    (file-in-dir-given ?cand - candidate ?a0 - file ?a1 - dir)
    (file-in-dir-depends-on ?part - entity ?a0 - file ?a1 - dir)
    (file-in-dir-settled ?a0 - file ?a1 - dir)
    (possibly-not-file-in-dir ?a0 - file ?a1 - dir))

  (:derived (possibly-not-file-in-dir ?a0 - file ?a1 - dir)
    (exists (?cand - candidate ?part - entity)
      (and
        (candidate-of ?cand ?part)
        (file-in-dir-depends-on ?part ?a0 ?a1)
        (not (ruled-out ?cand))
        (not (file-in-dir-given ?cand ?a0 ?a1))
        (not (file-in-dir-settled ?a0 ?a1)))))

  (:action cd-down
    :parameters (?cur-dir - dir ?child-dir - dir)
    :precondition (and (is-cur-dir ?cur-dir) (sub-dir ?cur-dir ?child-dir))
    :effect (and (is-cur-dir ?child-dir) (not (is-cur-dir ?cur-dir))))

  (:action cd-up
    :parameters (?cur-dir - dir ?par-dir - dir)
    :precondition (and (is-cur-dir ?cur-dir) (sub-dir ?par-dir ?cur-dir))
    :effect (and (is-cur-dir ?par-dir) (not (is-cur-dir ?cur-dir))))

  (:action ls
    :parameters (?cur-dir - dir ?file - file)
    :precondition (and (is-cur-dir ?cur-dir))
    :effect (and
                (forall (?cand - candidate ?part - entity)
                  (and
                    (when
                      (and
                        (candidate-of ?cand ?part)
                        (file-in-dir-depends-on ?part ?file ?cur-dir)
                        (not (file-in-dir-settled ?file ?cur-dir))
                        (file-in-dir ?file ?cur-dir)
                        (not (file-in-dir-given ?cand ?file ?cur-dir)))
                      (ruled-out ?cand))
                    (when
                      (and
                        (candidate-of ?cand ?part)
                        (file-in-dir-depends-on ?part ?file ?cur-dir)
                        (not (file-in-dir-settled ?file ?cur-dir))
                        (not (file-in-dir ?file ?cur-dir))
                        (file-in-dir-given ?cand ?file ?cur-dir))
                      (ruled-out ?cand))))))

  (:action mv
    :parameters (?file - file ?cur-dir - dir ?target-dir - dir)
    :precondition (and
                      (is-cur-dir ?cur-dir)
                      (file-in-dir ?file ?cur-dir)
                      (not (possibly-not-file-in-dir ?file ?cur-dir)))
    :effect (and
                (not (file-in-dir ?file ?cur-dir))
                (file-in-dir ?file ?target-dir)
                (file-in-dir-settled ?file ?cur-dir)
                (file-in-dir-settled ?file ?target-dir))))
