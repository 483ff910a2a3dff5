; Two floors of four rooms, joined by stairs from w2 to u1.
(define (problem ward-two-floors)
  (:domain ward)
  (:objects station w1 w2 w3 w4 u1 u2 u3 u4 - place
            pill syrup gauze - medicine)
  (:init (robot-at station) (hand-free)
         (link station w1) (link w1 station) (link w1 w2) (link w2 w1) (link w2 w3) (link w3 w2)
         (link w3 w4) (link w4 w3) (link w4 station) (link station w4)
         (stairs w2 u1) (stairs u1 w2)
         (link u1 u2) (link u2 u1) (link u2 u3) (link u3 u2) (link u3 u4) (link u4 u3)
         (= (total-cost) 0))
  (:goal (and (lies-at pill station) (lies-at syrup station) (lies-at gauze station)))
  (:metric minimize (total-cost)))
