; Converted by `portal import contingent` from bonetblai/cp2fsc-and-replanner at 87bdf04: benchmarks/replanner/CLG/elog/elog5/domain.pddl and benchmarks/replanner/CLG/elog/elog5/pfile5.
; Knowledge rule (docs/MODELLING.md, 'Contingent benchmarks'): a precondition or goal literal (P ...)
; on an uncertain predicate also needs (not (possibly-not-P ...)): no candidate left says otherwise.
; P-given is P in each candidate's worlds; a sensing action rules out the candidates it contradicts.
; Left out, as they do nothing and observe nothing that differs between worlds: sense-package-ap-t, sense-package-ap-a.
(define (domain logistics-conf)
  (:requirements
    :typing
    :negative-preconditions
    :disjunctive-preconditions
    :existential-preconditions
    :universal-preconditions
    :conditional-effects
    :derived-predicates)

  (:types obj truck location airplane city airport entity candidate)

  (:predicates
    (at-tl ?obj - truck ?loc - location)
    (at-ta ?obj - truck ?loc - airport)
    (at-aa ?obj - airplane ?loc - airport)
    (at-ol ?obj - obj ?loc - location)
    (at-oa ?obj - obj ?loc - airport)
    (in-ot ?obj1 - obj ?obj2 - truck)
    (in-oa ?obj1 - obj ?obj2 - airplane)
    (in-city-l ?loc - location ?city - city)
    (in-city-a ?loc - airport ?city - city)
    (in-city-t ?loc - truck ?city - city)
    (ruled-out ?cand - candidate)
    (candidate-of ?cand - candidate ?part - entity)
    (at-ol-given ?cand - candidate ?a0 - obj ?a1 - location)
    (at-ol-depends-on ?part - entity ?a0 - obj ?a1 - location)
    (at-ol-settled ?a0 - obj ?a1 - location)
    (possibly-not-at-ol ?a0 - obj ?a1 - location))

  (:derived (possibly-not-at-ol ?a0 - obj ?a1 - location)
    (exists (?cand - candidate ?part - entity)
      (and
        (candidate-of ?cand ?part)
        (at-ol-depends-on ?part ?a0 ?a1)
        (not (ruled-out ?cand))
        (not (at-ol-given ?cand ?a0 ?a1))
        (not (at-ol-settled ?a0 ?a1)))))

  (:action sense-package-loc-t
    :parameters (?obj - obj ?loc - location ?truck - truck)
    :precondition (and (at-tl ?truck ?loc))
    :effect (and
                (forall (?cand - candidate ?part - entity)
                  (and
                    (when
                      (and
                        (candidate-of ?cand ?part)
                        (at-ol-depends-on ?part ?obj ?loc)
                        (not (at-ol-settled ?obj ?loc))
                        (at-ol ?obj ?loc)
                        (not (at-ol-given ?cand ?obj ?loc)))
                      (ruled-out ?cand))
                    (when
                      (and
                        (candidate-of ?cand ?part)
                        (at-ol-depends-on ?part ?obj ?loc)
                        (not (at-ol-settled ?obj ?loc))
                        (not (at-ol ?obj ?loc))
                        (at-ol-given ?cand ?obj ?loc))
                      (ruled-out ?cand))))))

  (:action load-truck-loc
    :parameters (?obj - obj ?truck - truck ?loc - location ?city - city)
    :precondition (and
                      (at-tl ?truck ?loc)
                      (in-city-t ?truck ?city)
                      (in-city-l ?loc ?city)
                      (at-ol ?obj ?loc)
                      (not (possibly-not-at-ol ?obj ?loc)))
    :effect (and (not (at-ol ?obj ?loc)) (in-ot ?obj ?truck) (at-ol-settled ?obj ?loc)))

  (:action load-truck-ap
    :parameters (?obj - obj ?truck - truck ?loc - airport ?city - city)
    :precondition (and
                      (at-ta ?truck ?loc)
                      (in-city-t ?truck ?city)
                      (in-city-a ?loc ?city)
                      (at-oa ?obj ?loc))
    :effect (and (not (at-oa ?obj ?loc)) (in-ot ?obj ?truck)))

  (:action load-airplane
    :parameters (?obj - obj ?airplane - airplane ?loc - airport)
    :precondition (and (at-aa ?airplane ?loc) (at-oa ?obj ?loc))
    :effect (and (not (at-oa ?obj ?loc)) (in-oa ?obj ?airplane)))

  (:action unload-truck-loc
    :parameters (?obj - obj ?truck - truck ?loc - location ?city - city)
    :precondition (and (at-tl ?truck ?loc) (in-city-t ?truck ?city) (in-city-l ?loc ?city))
    :effect (and
                (when (in-ot ?obj ?truck) (and (not (in-ot ?obj ?truck)) (at-ol ?obj ?loc)))
                (when (and (in-ot ?obj ?truck)) (at-ol-settled ?obj ?loc))))

  (:action unload-truck-ap
    :parameters (?obj - obj ?truck - truck ?loc - airport ?city - city)
    :precondition (and (at-ta ?truck ?loc) (in-city-t ?truck ?city) (in-city-a ?loc ?city))
    :effect (and (when (in-ot ?obj ?truck) (and (not (in-ot ?obj ?truck)) (at-oa ?obj ?loc)))))

  (:action unload-airplane
    :parameters (?obj - obj ?airplane - airplane ?loc - airport)
    :precondition (and (at-aa ?airplane ?loc))
    :effect (and (when (in-oa ?obj ?airplane) (and (not (in-oa ?obj ?airplane)) (at-oa ?obj ?loc)))))

  (:action drive-truck-loc-ap
    :parameters (?truck - truck ?loc1 - location ?loc2 - airport ?city - city)
    :precondition (and
                      (at-tl ?truck ?loc1)
                      (in-city-l ?loc1 ?city)
                      (in-city-a ?loc2 ?city)
                      (in-city-t ?truck ?city))
    :effect (and (not (at-tl ?truck ?loc1)) (at-ta ?truck ?loc2)))

  (:action drive-truck-ap-loc
    :parameters (?truck - truck ?loc1 - airport ?loc2 - location ?city - city)
    :precondition (and
                      (at-ta ?truck ?loc1)
                      (in-city-a ?loc1 ?city)
                      (in-city-l ?loc2 ?city)
                      (in-city-t ?truck ?city))
    :effect (and (not (at-ta ?truck ?loc1)) (at-tl ?truck ?loc2)))

  (:action fly-airplane
    :parameters (?airplane - airplane ?loc1 - airport ?loc2 - airport)
    :precondition (and (at-aa ?airplane ?loc1))
    :effect (and (not (at-aa ?airplane ?loc1)) (at-aa ?airplane ?loc2))))
