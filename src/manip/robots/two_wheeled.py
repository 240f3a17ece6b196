"""A two-wheeled balancing robot: a body on two driven wheels, balanced upright from the
start (sheet 002; ``plants/two_wheeled.yaml`` with rolling, ``two_wheeled_cartpole.yaml``
the thesis's cart-pole form).

Decision (docs/plants.md): the LQR allows the body 0.3 m of travel and 0.2 rad of tilt."""

from manip.robots.registry import BrysonScales, PlantKind, register

TWO_WHEELED = register(
    PlantKind(
        name="two_wheeled",
        summary="a two-wheeled balancing robot: a body on two driven wheels",
        experiments=("balance",),
        balance=BrysonScales(actuated=0.3, pendulum=0.2, actuated_speed=1.0, pendulum_speed=2.0, input_share=1.0),
    )
)
