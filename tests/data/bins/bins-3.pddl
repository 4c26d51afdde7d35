(define (problem bins-3)
  (:domain sorting)
  (:objects worktable - table
            redbin greenbin - bin
            b1 ball m1 - block)
  (:init (handempty)
         (on b1 worktable) (on ball worktable) (on m1 worktable)
         (belongs b1 redbin) (belongs ball greenbin) (belongs m1 greenbin))
  (:goal (and (sorted b1) (sorted ball) (sorted m1)))
)
