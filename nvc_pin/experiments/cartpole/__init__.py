"""Cart-pole experiments of Section V-A: Figs. 3 and 4a (:mod:`.figures`), Monte Carlo (:mod:`.montecarlo`), the Q sweep (:mod:`.sweep`)."""
