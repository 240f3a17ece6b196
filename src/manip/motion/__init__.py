"""Motion in time: joint trajectories (:mod:`.trajectory`: quintic and cubic segments, limit
checks) and Cartesian paths (:mod:`.cartesian`)."""
