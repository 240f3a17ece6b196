"""The names of the feedforwards beside the PID, one vocabulary for every command and script
(:mod:`manip.control.controllers` implements them). A module of names alone: the command
line builds its options from it without loading the compiled loops."""

from __future__ import annotations

from manip.errors import InputError

#: ``none`` (the PID alone), ``static`` (gravity) or ``dynamic`` (inverse dynamics and friction)
FEEDFORWARDS = ("none", "static", "dynamic")
#: play's and its scripts' first words, still read: ``pid`` is ``none``, ``ff`` is ``dynamic``
CONTROLLERS = {"pid": "none", "ff": "dynamic"}


def feedforward_of(word: str) -> str:
    """The feedforward a word names (:data:`FEEDFORWARDS`, or the older :data:`CONTROLLERS`)."""
    if word in FEEDFORWARDS:
        return word
    if word in CONTROLLERS:
        return CONTROLLERS[word]
    raise InputError(f"the feedforward is one of {', '.join(FEEDFORWARDS)} (or pid / ff), got {word!r}")
