(define (problem tower-3)
  (:domain tower)
  (:objects side target - table
            c1 c2 - cylinder
            b1 - board)
  (:init (handempty)
         (build-on target)
         (on c1 side) (on c2 side) (on b1 side)
         (lt c1 c2))
  ; the objective is on the final geometry; symbolically only an empty hand
  (:goal (handempty))
)
