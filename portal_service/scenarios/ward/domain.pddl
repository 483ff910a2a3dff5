; Ward domain: a robot nurse finds a medicine and the patient who needs it, and gives it.
; Written the way a PDDL user writes it: sensing is a conditional effect under forall, leaving
; a place forgets what was seen there (a quantified effect), and doors cost more than a step.
; Knowledge rule: the robot picks up a medicine only where it has just spotted it, and treats a
; patient only where it has just met them; every move clears these flags and the one `looked`
; flag, so they add no state per place (a flag per place would multiply the belief space).
(define (domain ward)
  (:requirements :typing :negative-preconditions :conditional-effects :action-costs)
  (:types place medicine patient)
  (:predicates (robot-at ?p - place)
               (hallway ?from ?to - place)
               (door ?from ?to - place)
               (lies-at ?m - medicine ?p - place)
               (waits-at ?q - patient ?p - place)
               (spotted ?m - medicine)
               (met ?q - patient)
               (looked)
               (carrying ?m - medicine)
               (hands-free)
               (needs ?q - patient ?m - medicine)
               (treated ?q - patient))
  (:functions (total-cost) - number)

  (:action walk
    :parameters (?from ?to - place)
    :precondition (and (robot-at ?from) (hallway ?from ?to))
    :effect (and (not (robot-at ?from)) (robot-at ?to) (not (looked))
                 (forall (?m - medicine) (not (spotted ?m)))
                 (forall (?q - patient) (not (met ?q)))
                 (increase (total-cost) 1)))

  ; Opening a door and passing it takes three steps' time.
  (:action pass-door
    :parameters (?from ?to - place)
    :precondition (and (robot-at ?from) (door ?from ?to))
    :effect (and (not (robot-at ?from)) (robot-at ?to) (not (looked))
                 (forall (?m - medicine) (not (spotted ?m)))
                 (forall (?q - patient) (not (met ?q)))
                 (increase (total-cost) 3)))

  ; What is here becomes spotted or met (uncertainty.toml, [[observe]], says what it reveals).
  (:action look
    :parameters (?p - place)
    :precondition (and (robot-at ?p) (not (looked)))
    :effect (and (looked)
                 (forall (?m - medicine) (when (lies-at ?m ?p) (spotted ?m)))
                 (forall (?q - patient) (when (waits-at ?q ?p) (met ?q)))
                 (increase (total-cost) 1)))

  (:action pick-up
    :parameters (?m - medicine ?p - place)
    :precondition (and (robot-at ?p) (spotted ?m) (lies-at ?m ?p) (hands-free))
    :effect (and (not (lies-at ?m ?p)) (not (spotted ?m)) (not (hands-free)) (carrying ?m)
                 (increase (total-cost) 1)))

  (:action administer
    :parameters (?m - medicine ?q - patient ?p - place)
    :precondition (and (robot-at ?p) (met ?q) (waits-at ?q ?p) (carrying ?m) (needs ?q ?m))
    :effect (and (not (carrying ?m)) (hands-free) (treated ?q)
                 (increase (total-cost) 1))))
