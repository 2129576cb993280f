"""Applications on top of the library: the command line (:mod:`.cli`), the
figures (:mod:`.scenes`) and file output (:mod:`.output`)."""
