"""The seed's experiments reproduced: each diagram's ``reproduce:`` section run, its figures set
beside the seed's and its claims tested (:mod:`.reproduce`)."""
