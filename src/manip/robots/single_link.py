"""The thesis's test rig: one link on one driven joint (``robot_description/test_rig.yaml``)."""

from manip.robots.registry import ArmKind, register

SINGLE_LINK = register(
    ArmKind(
        name="single_link",
        summary="one driven link on a pivot (the thesis's test rig)",
        experiments=("rig",),
        joints=1,
        geometry="single_link",
    )
)
