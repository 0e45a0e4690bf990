"""Linear analysis: exact and approximate delay margins (:mod:`.delay_margins`) and the seed's
Ch. 8 figures (:mod:`.computing_delay`)."""
