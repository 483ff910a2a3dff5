; Converted by `portal import contingent` from bonetblai/cp2fsc-and-replanner at 87bdf04: benchmarks/replanner/CLG/clog/clog5/d.pddl and benchmarks/replanner/CLG/clog/clog5/p.pddl.
; Knowledge rule (docs/MODELLING.md, 'Contingent benchmarks'): a precondition or goal literal (P ...)
; on an uncertain predicate also needs (not (possibly-not-P ...)): no candidate left says otherwise.
; P-given is P in each candidate's worlds; a sensing action rules out the candidates it contradicts.
; Left out, as they do nothing and observe nothing that differs between worlds: sense_package_ap_t, sense_package_ap_a.
(define (domain logistics_cont)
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
    (at_tl ?obj - truck ?loc - location)
    (at_ta ?obj - truck ?loc - airport)
    (at_aa ?obj - airplane ?loc - airport)
    (at_ol ?obj - obj ?loc - location)
    (at_oa ?obj - obj ?loc - airport)
    (in_ot ?obj1 - obj ?obj2 - truck)
    (in_oa ?obj1 - obj ?obj2 - airplane)
    (in_city_l ?loc - location ?city - city)
    (in_city_a ?loc - airport ?city - city)
    (in_city_t ?loc - truck ?city - city)
    (ruled-out ?cand - candidate)
    (candidate-of ?cand - candidate ?part - entity)
    (at_ol-given ?cand - candidate ?a0 - obj ?a1 - location)
    (at_ol-depends-on ?part - entity ?a0 - obj ?a1 - location)
    (at_ol-settled ?a0 - obj ?a1 - location)
    (possibly-not-at_ol ?a0 - obj ?a1 - location))

  (:derived (possibly-not-at_ol ?a0 - obj ?a1 - location)
    (exists (?cand - candidate ?part - entity)
      (and
        (candidate-of ?cand ?part)
        (at_ol-depends-on ?part ?a0 ?a1)
        (not (ruled-out ?cand))
        (not (at_ol-given ?cand ?a0 ?a1))
        (not (at_ol-settled ?a0 ?a1)))))

  (:action sense_package_loc_t
    :parameters (?obj - obj ?loc - location ?truck - truck)
    :precondition (and (at_tl ?truck ?loc))
    :effect (and
                (forall (?cand - candidate ?part - entity)
                  (and
                    (when
                      (and
                        (candidate-of ?cand ?part)
                        (at_ol-depends-on ?part ?obj ?loc)
                        (not (at_ol-settled ?obj ?loc))
                        (at_ol ?obj ?loc)
                        (not (at_ol-given ?cand ?obj ?loc)))
                      (ruled-out ?cand))
                    (when
                      (and
                        (candidate-of ?cand ?part)
                        (at_ol-depends-on ?part ?obj ?loc)
                        (not (at_ol-settled ?obj ?loc))
                        (not (at_ol ?obj ?loc))
                        (at_ol-given ?cand ?obj ?loc))
                      (ruled-out ?cand))))))

  (:action load_truck_loc
    :parameters (?obj - obj ?truck - truck ?loc - location ?city - city)
    :precondition (and
                      (at_tl ?truck ?loc)
                      (in_city_t ?truck ?city)
                      (in_city_l ?loc ?city)
                      (at_ol ?obj ?loc)
                      (not (possibly-not-at_ol ?obj ?loc)))
    :effect (and (not (at_ol ?obj ?loc)) (in_ot ?obj ?truck) (at_ol-settled ?obj ?loc)))

  (:action load_truck_ap
    :parameters (?obj - obj ?truck - truck ?loc - airport ?city - city)
    :precondition (and
                      (at_ta ?truck ?loc)
                      (in_city_t ?truck ?city)
                      (in_city_a ?loc ?city)
                      (at_oa ?obj ?loc))
    :effect (and (not (at_oa ?obj ?loc)) (in_ot ?obj ?truck)))

  (:action load_airplane
    :parameters (?obj - obj ?airplane - airplane ?loc - airport)
    :precondition (and (at_aa ?airplane ?loc) (at_oa ?obj ?loc))
    :effect (and (not (at_oa ?obj ?loc)) (in_oa ?obj ?airplane)))

  (:action unload_truck_loc
    :parameters (?obj - obj ?truck - truck ?loc - location ?city - city)
    :precondition (and
                      (at_tl ?truck ?loc)
                      (in_city_t ?truck ?city)
                      (in_city_l ?loc ?city)
                      (in_ot ?obj ?truck))
    :effect (and (not (in_ot ?obj ?truck)) (at_ol ?obj ?loc) (at_ol-settled ?obj ?loc)))

  (:action unload_truck_ap
    :parameters (?obj - obj ?truck - truck ?loc - airport ?city - city)
    :precondition (and
                      (at_ta ?truck ?loc)
                      (in_city_t ?truck ?city)
                      (in_city_a ?loc ?city)
                      (in_ot ?obj ?truck))
    :effect (and (not (in_ot ?obj ?truck)) (at_oa ?obj ?loc)))

  (:action unload_airplane
    :parameters (?obj - obj ?airplane - airplane ?loc - airport)
    :precondition (and (at_aa ?airplane ?loc) (in_oa ?obj ?airplane))
    :effect (and (not (in_oa ?obj ?airplane)) (at_oa ?obj ?loc)))

  (:action drive_truck_loc_ap
    :parameters (?truck - truck ?loc1 - location ?loc2 - airport ?city - city)
    :precondition (and
                      (at_tl ?truck ?loc1)
                      (in_city_l ?loc1 ?city)
                      (in_city_a ?loc2 ?city)
                      (in_city_t ?truck ?city))
    :effect (and (not (at_tl ?truck ?loc1)) (at_ta ?truck ?loc2)))

  (:action drive_truck_ap_loc
    :parameters (?truck - truck ?loc1 - airport ?loc2 - location ?city - city)
    :precondition (and
                      (at_ta ?truck ?loc1)
                      (in_city_a ?loc1 ?city)
                      (in_city_l ?loc2 ?city)
                      (in_city_t ?truck ?city))
    :effect (and (not (at_ta ?truck ?loc1)) (at_tl ?truck ?loc2)))

  (:action fly_airplane
    :parameters (?airplane - airplane ?loc1 - airport ?loc2 - airport)
    :precondition (and (at_aa ?airplane ?loc1))
    :effect (and (not (at_aa ?airplane ?loc1)) (at_aa ?airplane ?loc2))))
