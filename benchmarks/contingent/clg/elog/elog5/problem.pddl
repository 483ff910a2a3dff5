(define (problem att-log0)
  (:domain logistics-conf)
  (:objects
    package1 package2 package3 - obj
    pgh-truck bos-truck phx-truck - truck
    airplane1 - airplane
    bos-po pgh-po phx-po - location
    bos-airport pgh-airport phx-airport - airport
    pgh bos phx - city
    entity-1 entity-2 entity-3 - entity
    cand-1-1 cand-1-2 cand-2-1 cand-2-2 cand-3-1 cand-3-2 - candidate)
  (:init
    (at-aa airplane1 pgh-airport)
    (at-tl bos-truck bos-po)
    (at-tl pgh-truck pgh-po)
    (at-tl phx-truck phx-po)
    (in-city-a bos-airport bos)
    (in-city-a pgh-airport pgh)
    (in-city-a phx-airport phx)
    (in-city-l bos-po bos)
    (in-city-l pgh-po pgh)
    (in-city-l phx-po phx)
    (in-city-t bos-truck bos)
    (in-city-t pgh-truck pgh)
    (in-city-t phx-truck phx)
    (candidate-of cand-1-1 entity-1)
    (candidate-of cand-1-2 entity-1)
    (candidate-of cand-2-1 entity-2)
    (candidate-of cand-2-2 entity-2)
    (candidate-of cand-3-1 entity-3)
    (candidate-of cand-3-2 entity-3)
    (at-ol-depends-on entity-1 package1 pgh-po)
    (at-ol-given cand-1-1 package1 pgh-po)
    (at-ol-depends-on entity-1 package1 phx-po)
    (at-ol-given cand-1-2 package1 phx-po)
    (at-ol-depends-on entity-2 package2 bos-po)
    (at-ol-given cand-2-2 package2 bos-po)
    (at-ol-depends-on entity-2 package2 pgh-po)
    (at-ol-given cand-2-1 package2 pgh-po)
    (at-ol-depends-on entity-3 package3 bos-po)
    (at-ol-given cand-3-1 package3 bos-po)
    (at-ol-depends-on entity-3 package3 phx-po)
    (at-ol-given cand-3-2 package3 phx-po))
  (:goal
    (and (at-oa package1 bos-airport) (at-oa package2 phx-airport) (at-oa package3 pgh-airport))))
