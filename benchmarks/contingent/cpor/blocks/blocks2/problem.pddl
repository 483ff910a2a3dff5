(define (problem bw-rand-3)
  (:domain blocksworld)
  (:objects
    b1 b2 - block
    entity-1 - entity
    cand-1-1 cand-1-2 - candidate)
  (:init
    (clear b2)
    (on-table b1)
    (same b1 b1)
    (same b2 b2)
    (candidate-of cand-1-1 entity-1)
    (candidate-of cand-1-2 entity-1)
    (clear-depends-on entity-1 b1)
    (clear-given cand-1-1 b1)
    (on-depends-on entity-1 b2 b1)
    (on-given cand-1-2 b2 b1)
    (on-table-depends-on entity-1 b2)
    (on-table-given cand-1-1 b2))
  (:goal (and (on b1 b2) (not (possibly-not-on b1 b2)))))
