; Office domain of the POrTAL paper: a robot fetches items whose locations are uncertain.
; Knowledge rule: the robot acts on an item only in the cell it has just sensed (sensed-here is
; cleared by every move), so every precondition below refers only to what the robot can know.
; One flag rather than one per cell keeps the determinized state space small for Fast Downward.
(define (domain office)
  (:requirements :strips :typing :negative-preconditions)
  (:types cell item - object
          container - item)
  (:predicates (robot-at ?c - cell)
               (connected ?from ?to - cell)
               (at ?i - item ?c - cell)
               (holding ?i - item)
               (hand-empty)
               (in ?i - item ?b - container)
               (sensed-here))

  (:action move
    :parameters (?from ?to - cell)
    :precondition (and (robot-at ?from) (connected ?from ?to))
    :effect (and (not (robot-at ?from)) (robot-at ?to) (not (sensed-here))))

  ; Reveals which items are in the cell (see uncertainty.toml, [[observe]]).
  (:action sense
    :parameters (?c - cell)
    :precondition (and (robot-at ?c) (not (sensed-here)))
    :effect (sensed-here))

  (:action grab
    :parameters (?i - item ?c - cell)
    :precondition (and (robot-at ?c) (sensed-here) (at ?i ?c) (hand-empty))
    :effect (and (not (at ?i ?c)) (not (hand-empty)) (holding ?i)))

  (:action put
    :parameters (?i - item ?c - cell)
    :precondition (and (robot-at ?c) (holding ?i))
    :effect (and (at ?i ?c) (hand-empty) (not (holding ?i))))

  ; A box with items in it is carried as one item.
  (:action put-in
    :parameters (?i - item ?b - container ?c - cell)
    :precondition (and (robot-at ?c) (sensed-here) (holding ?i) (at ?b ?c))
    :effect (and (in ?i ?b) (hand-empty) (not (holding ?i)))))
