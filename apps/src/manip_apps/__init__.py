"""manip's applications, on the library ``manip``: the ``manip`` command, the Textual
teach / execute app (``manip app``), the meshcat preview (``manip preview``) and headless
playback (``manip play``).

They live in a distribution of their own (``apps/``) so that the library never imports
them and does not depend on Textual or meshcat.
"""
