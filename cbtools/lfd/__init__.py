"""Learning from demonstration (Ch. 3): the ceiling-tile cell, GC / GCO / GCOT, refinement."""
