"""A rotary (Furuta) pendulum: a driven arm turning about a vertical axis, a passive pendulum
at its end, driven by a PWM amplifier (sheet 001; ``plants/rotary_pendulum.yaml``).

The design choices below are decisions (docs/plants.md): the LQR's Bryson scales allow the
arm a radian and the rod 0.05 rad; the swing-up asks for at most 2 g at the pivot, 60 % of
what the input can give, and centres the arm at a fifth of the pendulum's frequency."""

from manip.robots.registry import BrysonScales, PlantKind, SwingUpShape, register

ROTARY_PENDULUM = register(
    PlantKind(
        name="rotary_pendulum",
        summary="a rotary (Furuta) pendulum: a driven arm, a passive rod at its end",
        experiments=("swingup",),
        balance=BrysonScales(actuated=1.0, pendulum=0.05, actuated_speed=10.0, pendulum_speed=1.0, input_share=1.0),
        swing_up=SwingUpShape(n_cap=2.0, n_share=0.6, centring_share=0.2),
        swing_times=(6.0, 9.0),
    )
)
