"""A pendulum on a cart: a driven cart on a rail of limited length, a passive rod on it
(sheet 000; ``plants/cart_pendulum.yaml`` and the vendor's set).

Decisions (docs/plants.md): the LQR allows the cart 0.1 m and the rod 0.05 rad; a rail of
+-length pumps gently (at most 0.5 g, half of what the input gives) and centres the cart at a
tenth of the pendulum's frequency, well below it, with the rail ends' length control."""

from manip.robots.registry import BrysonScales, PlantKind, SwingUpShape, register

CART_PENDULUM = register(
    PlantKind(
        name="cart_pendulum",
        summary="a pendulum on a cart: a driven cart on a rail, a passive rod on it",
        experiments=("swingup",),
        balance=BrysonScales(actuated=0.1, pendulum=0.05, actuated_speed=1.0, pendulum_speed=1.0, input_share=1.0),
        swing_up=SwingUpShape(n_cap=0.5, n_share=0.5, centring_share=0.1, length_control=True),
        swing_times=(8.0, 11.0),
    )
)
