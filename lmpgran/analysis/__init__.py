"""From samples to physics: profiles, fits, observables, replica ensembles, the ceiling check, convergence, synthetic profiles, the MDAnalysis adapter."""
