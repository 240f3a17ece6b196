"""Running a plan on an arm: the runner (:mod:`.runner`: pacing, streaming, stops, logs) and
how a run ends on a signal (:mod:`.signals`)."""
