; The tower domain of Toussaint (IJCAI 2015), section 5: build the highest
; stable construction from cylinders, blocks and boards. There is no symbolic
; goal: the objective psi(x(T)) is on the final geometry.
;
; Rules (after the author's 2015 code): every piece starts on the side table
; and is manipulated at most once; posts (cylinders, blocks) go on the target
; table or on a placed board; a board goes on one clear placed post or on two.
; "Two posts of equal depth" is enforced geometrically by level 1 (contact
; equalities make the supporters' tops meet the board's underside), not here.
;
; The movable/support extension (see pddl/README.md):
;; hybrid: support on
;; hybrid: grasp holding
;; hybrid: movable movable
;; hybrid: fixed table
;; hybrid: objective tower
(define (domain tower)
  (:requirements :strips :typing :negative-preconditions :equality)
  (:types thing - object
          table piece - thing
          post board - piece
          cylinder block - post)
  (:predicates
    (on ?x - piece ?y - thing)        ; ?x rests on ?y
    (holding ?x - piece)              ; ?x is in the gripper
    (handempty)
    (clear ?x - post)                 ; no board rests on post ?x
    (movable ?x - piece)              ; ?x was placed: its pose is free in X*
    (build-on ?t - table)             ; the table to build on
    (lt ?x - post ?y - post))         ; static order on posts (one action per pair)

  (:action pick
    :parameters (?x - piece ?t - table)
    :precondition (and (handempty) (on ?x ?t) (not (movable ?x)) (not (build-on ?t)))
    :effect (and (holding ?x) (not (handempty)) (not (on ?x ?t))))

  (:action place-post-on-table
    :parameters (?x - post ?t - table)
    :precondition (and (holding ?x) (build-on ?t))
    :effect (and (on ?x ?t) (movable ?x) (clear ?x) (handempty) (not (holding ?x))))

  (:action place-post-on-board
    :parameters (?x - post ?b - board)
    :precondition (and (holding ?x) (movable ?b))
    :effect (and (on ?x ?b) (movable ?x) (clear ?x) (handempty) (not (holding ?x))))

  (:action place-board-on-post
    :parameters (?b - board ?p - post)
    :precondition (and (holding ?b) (clear ?p) (movable ?p))
    :effect (and (on ?b ?p) (movable ?b) (not (clear ?p)) (handempty) (not (holding ?b))))

  (:action place-board-on-two-posts
    :parameters (?b - board ?p - post ?q - post)
    :precondition (and (holding ?b) (lt ?p ?q) (clear ?p) (clear ?q) (movable ?p) (movable ?q))
    :effect (and (on ?b ?p) (on ?b ?q) (movable ?b) (not (clear ?p)) (not (clear ?q))
                 (handempty) (not (holding ?b))))
)
