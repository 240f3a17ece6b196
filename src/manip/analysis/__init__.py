"""Looking back at runs: identification from run logs (:mod:`.identify`), PID tuning
(:mod:`.tune`), the thesis's experiments (:mod:`.experiments`) and their figures
(:mod:`.plotting`)."""
