"""The thesis's arm: a rotating column, a shoulder and an elbow, every joint driven by a
brushed DC gear-motor with an encoder (``robot_description/manip3.yaml``)."""

from manip.robots.registry import ArmKind, register

RRR_ARM = register(
    ArmKind(
        name="rrr_arm",
        summary="an RRR arm: column, shoulder and elbow, each driven and measured",
        experiments=("arm", "calibrate"),
        joints=3,
        geometry="three_links",
    )
)
