"""Closing the loop: the PID per joint and the feedforward (:mod:`.controllers`)."""
