; Converted by `portal import contingent` from bonetblai/cp2fsc-and-replanner at 87bdf04: benchmarks/replanner/CLG/unix/unix3/d.pddl and benchmarks/replanner/CLG/unix/unix3/p.pddl.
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
    (file_in_dir ?file - file ?dir - dir)
    (sub_dir ?par_dir - dir ?child_dir - dir)
    (is_cur_dir ?d - dir)
    (ruled-out ?cand - candidate)
    (candidate-of ?cand - candidate ?part - entity)
    (file_in_dir-given ?cand - candidate ?a0 - file ?a1 - dir)
    (file_in_dir-depends-on ?part - entity ?a0 - file ?a1 - dir)
    (file_in_dir-settled ?a0 - file ?a1 - dir)
    (possibly-not-file_in_dir ?a0 - file ?a1 - dir))

  (:derived (possibly-not-file_in_dir ?a0 - file ?a1 - dir)
    (exists (?cand - candidate ?part - entity)
      (and
        (candidate-of ?cand ?part)
        (file_in_dir-depends-on ?part ?a0 ?a1)
        (not (ruled-out ?cand))
        (not (file_in_dir-given ?cand ?a0 ?a1))
        (not (file_in_dir-settled ?a0 ?a1)))))

  (:action cd_down
    :parameters (?cur_dir - dir ?child_dir - dir)
    :precondition (and (is_cur_dir ?cur_dir) (sub_dir ?cur_dir ?child_dir))
    :effect (and (is_cur_dir ?child_dir) (not (is_cur_dir ?cur_dir))))

  (:action cd_up
    :parameters (?cur_dir - dir ?par_dir - dir)
    :precondition (and (is_cur_dir ?cur_dir) (sub_dir ?par_dir ?cur_dir))
    :effect (and (is_cur_dir ?par_dir) (not (is_cur_dir ?cur_dir))))

  (:action ls
    :parameters (?cur_dir - dir ?file - file)
    :precondition (and (is_cur_dir ?cur_dir))
    :effect (and
                (forall (?cand - candidate ?part - entity)
                  (and
                    (when
                      (and
                        (candidate-of ?cand ?part)
                        (file_in_dir-depends-on ?part ?file ?cur_dir)
                        (not (file_in_dir-settled ?file ?cur_dir))
                        (file_in_dir ?file ?cur_dir)
                        (not (file_in_dir-given ?cand ?file ?cur_dir)))
                      (ruled-out ?cand))
                    (when
                      (and
                        (candidate-of ?cand ?part)
                        (file_in_dir-depends-on ?part ?file ?cur_dir)
                        (not (file_in_dir-settled ?file ?cur_dir))
                        (not (file_in_dir ?file ?cur_dir))
                        (file_in_dir-given ?cand ?file ?cur_dir))
                      (ruled-out ?cand))))))

  (:action mv
    :parameters (?file - file ?cur_dir - dir ?target_dir - dir)
    :precondition (and
                      (is_cur_dir ?cur_dir)
                      (file_in_dir ?file ?cur_dir)
                      (not (possibly-not-file_in_dir ?file ?cur_dir)))
    :effect (and
                (not (file_in_dir ?file ?cur_dir))
                (file_in_dir ?file ?target_dir)
                (file_in_dir-settled ?file ?cur_dir)
                (file_in_dir-settled ?file ?target_dir))))
