; Elevator domain of the POrTAL paper: two floors joined by a 10-cell elevator. The robot fetches
; a package, gives it to the recipient, then reports to the staff member; all three are at
; uncertain locations. The robot acts only in the cell it has just sensed (sensed-here is cleared
; by every move), so preconditions refer only to what the robot can know.
(define (domain elevator)
  (:requirements :strips :typing :negative-preconditions)
  (:types cell item person - object)
  (:predicates (robot-at ?c - cell)
               (connected ?from ?to - cell)
               (at ?i - item ?c - cell)
               (person-at ?p - person ?c - cell)
               (holding ?i - item)
               (hand-empty)
               (sensed-here)
               (wants ?p - person ?i - item)
               (supervisor ?p - person)
               (delivered ?i - item ?p - person)
               (handed-over)
               (reported ?p - person))

  (:action move
    :parameters (?from ?to - cell)
    :precondition (and (robot-at ?from) (connected ?from ?to))
    :effect (and (not (robot-at ?from)) (robot-at ?to) (not (sensed-here))))

  ; Reveals which items and people are in the cell (see uncertainty.toml, [[observe]]).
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

  (:action give
    :parameters (?i - item ?p - person ?c - cell)
    :precondition (and (robot-at ?c) (sensed-here) (person-at ?p ?c) (holding ?i) (wants ?p ?i))
    :effect (and (delivered ?i ?p) (handed-over) (hand-empty) (not (holding ?i))))

  (:action report
    :parameters (?p - person ?c - cell)
    :precondition (and (robot-at ?c) (sensed-here) (person-at ?p ?c) (supervisor ?p) (handed-over))
    :effect (reported ?p)))
