; A cup, a block and a board: the highest spot is the board on the block
; (or the cup directly on the block).
(define (problem cup-3)
  (:domain cup)
  (:objects table - surface
            k1 - block
            b1 - board
            cup - container)
  (:init (handempty)
         (on k1 table) (on b1 table) (on cup table))
  (:goal (handempty))
)
