"""Reports a user reads: the stability-margin report (:mod:`.report`) and the picture of a
diagram (:mod:`.graph`)."""
