"""The arm as a model: its parameter file (:mod:`.params`, read by :mod:`.schema`), the URDF
generated from it (:mod:`.urdf`), the robot (:mod:`.robot`: Pinocchio, kinematics, dynamics),
analytic and numeric inverse kinematics (:mod:`.kinematics`, :mod:`.placo_ik`), the three
dynamics formulations (:mod:`.dynamics`) and the DC drives (:mod:`.drive`)."""
