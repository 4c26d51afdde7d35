; "Put the cup as high as possible" (Toussaint, IJCAI 2015, introduction).
;
; Boards, cylinders and blocks build a support structure on the table; the cup
; goes on top of it. There is no symbolic goal besides an empty hand: the
; objective is the cup's height in the final geometry.
;
; Rules as in the tower domain: every piece starts on a table and is
; manipulated at most once (pick requires a piece that was never placed);
; posts (cylinders, blocks) go on a table or on a placed board; a board goes on
; one clear placed post or on two (ordered by the static lt facts, one action
; per pair). The cup goes on a table, a placed board or a clear placed block,
; and supports nothing (no action places anything on a cup).
;
; The movable/support extension (see pddl/README.md):
;; hybrid: support on
;; hybrid: grasp holding
;; hybrid: movable movable
;; hybrid: fixed surface
;; hybrid: objective cup-height
(define (domain cup)
  (:requirements :strips :typing :negative-preconditions :equality)
  (:types thing - object
          surface piece - thing
          post board container - piece
          cylinder block - post)
  (:predicates
    (on ?x - piece ?y - thing)        ; ?x rests on ?y
    (holding ?x - piece)              ; ?x is in the gripper
    (handempty)
    (clear ?x - post)                 ; nothing rests on post ?x
    (movable ?x - piece)              ; ?x was placed: its pose is free in X*
    (lt ?x - post ?y - post))         ; static order on posts (one action per pair)

  (:action pick
    :parameters (?x - piece ?t - surface)
    :precondition (and (handempty) (on ?x ?t) (not (movable ?x)))
    :effect (and (holding ?x) (not (handempty)) (not (on ?x ?t))))

  (:action place-post-on-table
    :parameters (?x - post ?t - surface)
    :precondition (and (holding ?x))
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

  (:action place-cup-on-table
    :parameters (?c - container ?t - surface)
    :precondition (and (holding ?c))
    :effect (and (on ?c ?t) (movable ?c) (handempty) (not (holding ?c))))

  (:action place-cup-on-board
    :parameters (?c - container ?b - board)
    :precondition (and (holding ?c) (movable ?b))
    :effect (and (on ?c ?b) (movable ?c) (handempty) (not (holding ?c))))

  (:action place-cup-on-block
    :parameters (?c - container ?k - block)
    :precondition (and (holding ?c) (clear ?k) (movable ?k))
    :effect (and (on ?c ?k) (movable ?c) (not (clear ?k)) (handempty) (not (holding ?c))))
)
