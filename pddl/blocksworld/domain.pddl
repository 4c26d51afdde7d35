; Geometric blocks world: blocks on a fixed table (type surface), one gripper.
;
; Like the 4-operator IPC blocks world, but the table is an object (so a block
; rests "on" it through the same support predicate as on another block) and a
; placed block becomes movable: its pose is free in the end space X*.
;
; The movable/support extension (see pddl/README.md):
;; hybrid: support on
;; hybrid: grasp holding
;; hybrid: movable movable
;; hybrid: fixed surface
(define (domain blocksworld)
  (:requirements :strips :typing :negative-preconditions :equality)
  (:types thing - object
          surface block - thing)
  (:predicates
    (on ?x - block ?y - thing)   ; ?x rests on ?y
    (clear ?x - block)           ; nothing rests on block ?x
    (holding ?x - block)         ; ?x is in the gripper
    (handempty)
    (movable ?x - block))        ; ?x was placed: its pose is free in X*

  (:action pick
    :parameters (?x - block ?t - surface)
    :precondition (and (handempty) (clear ?x) (on ?x ?t))
    :effect (and (holding ?x) (not (handempty)) (not (clear ?x)) (not (on ?x ?t))))

  (:action unstack
    :parameters (?x - block ?y - block)
    :precondition (and (handempty) (clear ?x) (on ?x ?y))
    :effect (and (holding ?x) (clear ?y) (not (handempty)) (not (clear ?x)) (not (on ?x ?y))))

  (:action place
    :parameters (?x - block ?t - surface)
    :precondition (and (holding ?x))
    :effect (and (on ?x ?t) (clear ?x) (movable ?x) (handempty) (not (holding ?x))))

  (:action stack
    :parameters (?x - block ?y - block)
    :precondition (and (holding ?x) (clear ?y) (not (= ?x ?y)))
    :effect (and (on ?x ?y) (clear ?x) (movable ?x) (handempty)
                 (not (holding ?x)) (not (clear ?y))))
)
