"""The body prior the hand-object layer's tests run with.

The copy the shipped hand-object policy carries (and was trained with), not the shipped body
prior: the tests pin wrist-control and scripted-grasp mechanics measured with it, and a newly
shipped body prior (which drives the legs and the other arm there) must not move them.
"""

BODY_PRIOR = "hoi_cpu/priors/body.zip"
