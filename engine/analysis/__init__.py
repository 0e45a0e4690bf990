"""Linear analysis: a diagram's loop linearised from its blocks' CasADi equations
(:mod:`.linearize`), the margins of that loop (:mod:`.loop_margins`), exact and approximate
delay margins of given loops (:mod:`.delay_margins`) and the seed's Ch. 8 figures
(:mod:`.computing_delay`)."""
