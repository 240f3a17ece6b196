"""Taught movements: the library of movement files (:mod:`.library`), teaching by jogging,
recording and free-drive (:mod:`.teach`), playback and scripts (:mod:`.playback`), and the
shipped demos (``demos/``)."""
