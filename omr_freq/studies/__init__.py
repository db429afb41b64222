"""Studies built on the core; :mod:`.ren2020` is the paper (Ren, Ding, Ma, ISA Trans. 2020)."""
