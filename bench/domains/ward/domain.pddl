; A ward robot fetches medicines from the rooms to the nurses' station. It senses the usual PDDL
; way, by a conditional effect under forall (look spots every medicine lying where it is), and
; forgets what it spotted when it moves (a universally quantified effect). The stairs cost 3.
(define (domain ward)
  (:requirements :typing :conditional-effects :negative-preconditions :action-costs)
  (:types place medicine)
  (:predicates (robot-at ?p - place) (link ?a ?b - place) (stairs ?a ?b - place)
               (lies-at ?m - medicine ?p - place) (spotted ?m - medicine)
               (carrying ?m - medicine) (hand-free))
  (:functions (total-cost) - number)

  (:action move
    :parameters (?a ?b - place)
    :precondition (and (robot-at ?a) (link ?a ?b))
    :effect (and (not (robot-at ?a)) (robot-at ?b)
                 (forall (?m - medicine) (not (spotted ?m)))
                 (increase (total-cost) 1)))

  (:action climb
    :parameters (?a ?b - place)
    :precondition (and (robot-at ?a) (stairs ?a ?b))
    :effect (and (not (robot-at ?a)) (robot-at ?b)
                 (forall (?m - medicine) (not (spotted ?m)))
                 (increase (total-cost) 3)))

  (:action look
    :parameters (?p - place)
    :precondition (robot-at ?p)
    :effect (and (forall (?m - medicine) (when (lies-at ?m ?p) (spotted ?m)))
                 (increase (total-cost) 1)))

  (:action take
    :parameters (?m - medicine ?p - place)
    :precondition (and (robot-at ?p) (spotted ?m) (lies-at ?m ?p) (hand-free))
    :effect (and (not (lies-at ?m ?p)) (carrying ?m) (not (hand-free)) (increase (total-cost) 1)))

  (:action drop
    :parameters (?m - medicine ?p - place)
    :precondition (and (robot-at ?p) (carrying ?m))
    :effect (and (lies-at ?m ?p) (not (carrying ?m)) (hand-free) (increase (total-cost) 1))))
