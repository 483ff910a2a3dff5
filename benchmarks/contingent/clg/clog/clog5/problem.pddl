(define (problem att_log0)
  (:domain logistics_cont)
  (:objects
    package1 package2 package3 - obj
    pgh_truck bos_truck phx_truck - truck
    airplane1 - airplane
    bos_po pgh_po phx_po - location
    bos_airport pgh_airport phx_airport - airport
    pgh bos phx - city
    entity-1 entity-2 entity-3 - entity
    cand-1-1 cand-1-2 cand-2-1 cand-2-2 cand-3-1 cand-3-2 - candidate)
  (:init
    (at_aa airplane1 pgh_airport)
    (at_tl bos_truck bos_po)
    (at_tl pgh_truck pgh_po)
    (at_tl phx_truck phx_po)
    (in_city_a bos_airport bos)
    (in_city_a pgh_airport pgh)
    (in_city_a phx_airport phx)
    (in_city_l bos_po bos)
    (in_city_l pgh_po pgh)
    (in_city_l phx_po phx)
    (in_city_t bos_truck bos)
    (in_city_t pgh_truck pgh)
    (in_city_t phx_truck phx)
    (candidate-of cand-1-1 entity-1)
    (candidate-of cand-1-2 entity-1)
    (candidate-of cand-2-1 entity-2)
    (candidate-of cand-2-2 entity-2)
    (candidate-of cand-3-1 entity-3)
    (candidate-of cand-3-2 entity-3)
    (at_ol-depends-on entity-1 package1 pgh_po)
    (at_ol-given cand-1-1 package1 pgh_po)
    (at_ol-depends-on entity-1 package1 phx_po)
    (at_ol-given cand-1-2 package1 phx_po)
    (at_ol-depends-on entity-2 package2 bos_po)
    (at_ol-given cand-2-2 package2 bos_po)
    (at_ol-depends-on entity-2 package2 pgh_po)
    (at_ol-given cand-2-1 package2 pgh_po)
    (at_ol-depends-on entity-3 package3 bos_po)
    (at_ol-given cand-3-1 package3 bos_po)
    (at_ol-depends-on entity-3 package3 phx_po)
    (at_ol-given cand-3-2 package3 phx_po))
  (:goal
    (and (at_oa package1 bos_airport) (at_oa package2 phx_airport) (at_oa package3 pgh_airport))))
