; Converted by `portal import contingent` from bonetblai/cp2fsc-and-replanner at 87bdf04: benchmarks/replanner/CLG/medpks/medpks010/d.pddl and benchmarks/replanner/CLG/medpks/medpks010/p.pddl.
; Knowledge rule (docs/MODELLING.md, 'Contingent benchmarks'): a precondition or goal literal (P ...)
; on an uncertain predicate also needs (not (possibly-not-P ...)): no candidate left says otherwise.
; P-given is P in each candidate's worlds; a sensing action rules out the candidates it contradicts.
(define (domain medicalpks10)
  (:requirements
    :typing
    :negative-preconditions
    :disjunctive-preconditions
    :existential-preconditions
    :universal-preconditions
    :conditional-effects
    :derived-predicates)

  (:types illness dye entity candidate)

  (:constants
    i0 i1 i2 i3 i4 i5 i6 i7 i8 i9 i10 - illness
    s0 s1 s2 s3 s4 s5 s6 s7 s8 s9 s10 - dye)

  (:predicates
    (ndead)
    (stain ?i - dye)
    (ill ?i - illness)
    (ruled-out ?cand - candidate)
    (candidate-of ?cand - candidate ?part - entity)
    (ill-given ?cand - candidate ?a0 - illness)
    (ill-depends-on ?part - entity ?a0 - illness)
    (stain-given ?cand - candidate ?a0 - dye)
    (stain-depends-on ?part - entity ?a0 - dye)
    (possibly-not-ill ?a0 - illness))

  (:derived (possibly-not-ill ?a0 - illness)
    (exists (?cand - candidate ?part - entity)
      (and
        (candidate-of ?cand ?part)
        (ill-depends-on ?part ?a0)
        (not (ruled-out ?cand))
        (not (ill-given ?cand ?a0)))))

  (:action inspect-stain
    :parameters (?i - dye)
    :precondition (and (ndead))
    :effect (and
                (forall (?cand - candidate ?part - entity)
                  (and
                    (when
                      (and
                        (candidate-of ?cand ?part)
                        (stain-depends-on ?part ?i)
                        (stain ?i)
                        (not (stain-given ?cand ?i)))
                      (ruled-out ?cand))
                    (when
                      (and
                        (candidate-of ?cand ?part)
                        (stain-depends-on ?part ?i)
                        (not (stain ?i))
                        (stain-given ?cand ?i))
                      (ruled-out ?cand))))))

  (:action medicate1
    :parameters ()
    :precondition (and (ndead) (ill i1) (not (possibly-not-ill i1)))
    :effect (and
                (when (ill i1) (ill i0))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (ill-depends-on ?part i0)
                      (or
                        (and (ill-depends-on ?part i1) (ill-given ?cand i1))
                        (and (not (ill-depends-on ?part i1)) (ill i1))))
                    (ill-given ?cand i0)))))

  (:action medicate2
    :parameters ()
    :precondition (and (ndead) (ill i2) (not (possibly-not-ill i2)))
    :effect (and
                (when (ill i2) (ill i0))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (ill-depends-on ?part i0)
                      (or
                        (and (ill-depends-on ?part i2) (ill-given ?cand i2))
                        (and (not (ill-depends-on ?part i2)) (ill i2))))
                    (ill-given ?cand i0)))))

  (:action medicate3
    :parameters ()
    :precondition (and (ndead) (ill i3) (not (possibly-not-ill i3)))
    :effect (and
                (when (ill i3) (ill i0))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (ill-depends-on ?part i0)
                      (or
                        (and (ill-depends-on ?part i3) (ill-given ?cand i3))
                        (and (not (ill-depends-on ?part i3)) (ill i3))))
                    (ill-given ?cand i0)))))

  (:action medicate4
    :parameters ()
    :precondition (and (ndead) (ill i4) (not (possibly-not-ill i4)))
    :effect (and
                (when (ill i4) (ill i0))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (ill-depends-on ?part i0)
                      (or
                        (and (ill-depends-on ?part i4) (ill-given ?cand i4))
                        (and (not (ill-depends-on ?part i4)) (ill i4))))
                    (ill-given ?cand i0)))))

  (:action medicate5
    :parameters ()
    :precondition (and (ndead) (ill i5) (not (possibly-not-ill i5)))
    :effect (and
                (when (ill i5) (ill i0))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (ill-depends-on ?part i0)
                      (or
                        (and (ill-depends-on ?part i5) (ill-given ?cand i5))
                        (and (not (ill-depends-on ?part i5)) (ill i5))))
                    (ill-given ?cand i0)))))

  (:action medicate6
    :parameters ()
    :precondition (and (ndead) (ill i6) (not (possibly-not-ill i6)))
    :effect (and
                (when (ill i6) (ill i0))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (ill-depends-on ?part i0)
                      (or
                        (and (ill-depends-on ?part i6) (ill-given ?cand i6))
                        (and (not (ill-depends-on ?part i6)) (ill i6))))
                    (ill-given ?cand i0)))))

  (:action medicate7
    :parameters ()
    :precondition (and (ndead) (ill i7) (not (possibly-not-ill i7)))
    :effect (and
                (when (ill i7) (ill i0))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (ill-depends-on ?part i0)
                      (or
                        (and (ill-depends-on ?part i7) (ill-given ?cand i7))
                        (and (not (ill-depends-on ?part i7)) (ill i7))))
                    (ill-given ?cand i0)))))

  (:action medicate8
    :parameters ()
    :precondition (and (ndead) (ill i8) (not (possibly-not-ill i8)))
    :effect (and
                (when (ill i8) (ill i0))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (ill-depends-on ?part i0)
                      (or
                        (and (ill-depends-on ?part i8) (ill-given ?cand i8))
                        (and (not (ill-depends-on ?part i8)) (ill i8))))
                    (ill-given ?cand i0)))))

  (:action medicate9
    :parameters ()
    :precondition (and (ndead) (ill i9) (not (possibly-not-ill i9)))
    :effect (and
                (when (ill i9) (ill i0))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (ill-depends-on ?part i0)
                      (or
                        (and (ill-depends-on ?part i9) (ill-given ?cand i9))
                        (and (not (ill-depends-on ?part i9)) (ill i9))))
                    (ill-given ?cand i0)))))

  (:action medicate10
    :parameters ()
    :precondition (and (ndead) (ill i10) (not (possibly-not-ill i10)))
    :effect (and
                (when (ill i10) (ill i0))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (ill-depends-on ?part i0)
                      (or
                        (and (ill-depends-on ?part i10) (ill-given ?cand i10))
                        (and (not (ill-depends-on ?part i10)) (ill i10))))
                    (ill-given ?cand i0)))))

  (:action do-stain
    :parameters ()
    :precondition (and (ndead))
    :effect (and
                (when (ill i1) (stain s1))
                (when (ill i2) (stain s2))
                (when (ill i3) (stain s3))
                (when (ill i4) (stain s4))
                (when (ill i5) (stain s5))
                (when (ill i6) (stain s6))
                (when (ill i7) (stain s7))
                (when (ill i8) (stain s8))
                (when (ill i9) (stain s9))
                (when (ill i10) (stain s10))
                (when (ill i0) (stain s0))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (stain-depends-on ?part s1)
                      (or
                        (and (ill-depends-on ?part i1) (ill-given ?cand i1))
                        (and (not (ill-depends-on ?part i1)) (ill i1))))
                    (stain-given ?cand s1)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (stain-depends-on ?part s2)
                      (or
                        (and (ill-depends-on ?part i2) (ill-given ?cand i2))
                        (and (not (ill-depends-on ?part i2)) (ill i2))))
                    (stain-given ?cand s2)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (stain-depends-on ?part s3)
                      (or
                        (and (ill-depends-on ?part i3) (ill-given ?cand i3))
                        (and (not (ill-depends-on ?part i3)) (ill i3))))
                    (stain-given ?cand s3)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (stain-depends-on ?part s4)
                      (or
                        (and (ill-depends-on ?part i4) (ill-given ?cand i4))
                        (and (not (ill-depends-on ?part i4)) (ill i4))))
                    (stain-given ?cand s4)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (stain-depends-on ?part s5)
                      (or
                        (and (ill-depends-on ?part i5) (ill-given ?cand i5))
                        (and (not (ill-depends-on ?part i5)) (ill i5))))
                    (stain-given ?cand s5)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (stain-depends-on ?part s6)
                      (or
                        (and (ill-depends-on ?part i6) (ill-given ?cand i6))
                        (and (not (ill-depends-on ?part i6)) (ill i6))))
                    (stain-given ?cand s6)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (stain-depends-on ?part s7)
                      (or
                        (and (ill-depends-on ?part i7) (ill-given ?cand i7))
                        (and (not (ill-depends-on ?part i7)) (ill i7))))
                    (stain-given ?cand s7)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (stain-depends-on ?part s8)
                      (or
                        (and (ill-depends-on ?part i8) (ill-given ?cand i8))
                        (and (not (ill-depends-on ?part i8)) (ill i8))))
                    (stain-given ?cand s8)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (stain-depends-on ?part s9)
                      (or
                        (and (ill-depends-on ?part i9) (ill-given ?cand i9))
                        (and (not (ill-depends-on ?part i9)) (ill i9))))
                    (stain-given ?cand s9)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (stain-depends-on ?part s10)
                      (or
                        (and (ill-depends-on ?part i10) (ill-given ?cand i10))
                        (and (not (ill-depends-on ?part i10)) (ill i10))))
                    (stain-given ?cand s10)))
                (forall (?cand - candidate ?part - entity)
                  (when
                    (and
                      (candidate-of ?cand ?part)
                      (stain-depends-on ?part s0)
                      (or
                        (and (ill-depends-on ?part i0) (ill-given ?cand i0))
                        (and (not (ill-depends-on ?part i0)) (ill i0))))
                    (stain-given ?cand s0))))))
