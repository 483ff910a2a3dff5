(define (problem unix-3)
  (:domain unix)
  (:objects
    root sub1 sub2 sub11 sub12 sub21 sub22 - dir
    my-file - file
    entity-1 - entity
    cand-1-1 cand-1-2 cand-1-3 cand-1-4 - candidate)
  (:init
    (is-cur-dir root)
    (sub-dir root sub1)
    (sub-dir root sub2)
    (sub-dir sub1 sub11)
    (sub-dir sub1 sub12)
    (sub-dir sub2 sub21)
    (sub-dir sub2 sub22)
    (candidate-of cand-1-1 entity-1)
    (candidate-of cand-1-2 entity-1)
    (candidate-of cand-1-3 entity-1)
    (candidate-of cand-1-4 entity-1)
    (file-in-dir-depends-on entity-1 my-file sub11)
    (file-in-dir-given cand-1-1 my-file sub11)
    (file-in-dir-depends-on entity-1 my-file sub12)
    (file-in-dir-given cand-1-3 my-file sub12)
    (file-in-dir-depends-on entity-1 my-file sub21)
    (file-in-dir-given cand-1-2 my-file sub21)
    (file-in-dir-depends-on entity-1 my-file sub22)
    (file-in-dir-given cand-1-4 my-file sub22))
  (:goal (and (file-in-dir my-file root) (not (possibly-not-file-in-dir my-file root)))))
