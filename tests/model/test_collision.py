"""The collision model (issue 25): the arm's capsules and its world, against coal, in plans,
jogs, waypoints, the library and a user's own world file."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from manip.arm.simulated import SimArm
from manip.errors import ParameterError
from manip.model.collision import CoalChecker, CollisionError, CollisionModel
from manip.model.params import DESCRIPTION_DIR, load_params
from manip.model.robot import Robot
from manip.model.world import read_world
from manip.motion.trajectory import via_points
from manip.movements.library import Movement, Waypoint, playable_problem
from manip.movements.teach import Teacher
from manip.run.runner import Runner, RunOptions

WORLD = DESCRIPTION_DIR / "worlds" / "manip3.yaml"


@pytest.fixture(scope="module")
def robot():
    return Robot.load("manip3")


@pytest.fixture(scope="module")
def model(robot):
    return CollisionModel.of(robot)


def _ik(robot, point, near=None):
    solution = robot.ik(np.array(point, dtype=float), q_near=near, elbow="up")
    assert solution.success, solution.reason
    return np.asarray(solution.q)


def test_the_hanging_pose_and_the_ready_pose_are_clear_and_every_pair_is_named(model):
    assert model.first_hit(np.zeros((1, 3))) is None
    assert model.first_hit(np.array([model.world.ready])) is None
    names = {str(p) for p in model.pairs}
    assert {"forearm and tablet", "pen and tablet", "post and forearm", "upper_arm and pen"} <= names
    assert "post and base" not in names  # the base carries the column
    assert "upper_arm and forearm" not in names and "forearm and pen" not in names  # adjacent
    pen_tablet = next(p for p in model.pairs if str(p) == "pen and tablet")
    assert pen_tablet.allowed == pytest.approx(-0.003)  # the pen may press 3 mm into the drawing surface
    assert all(p.allowed == pytest.approx(0.010) for p in model.pairs if p is not pen_tablet)


def test_10000_random_poses_agree_with_a_brute_force_coal_computation(robot, model):
    """Pinocchio's geometry model from the URDF's <collision> elements, with the world as
    coal shapes, one computeDistances per pose: where a pair is within NEAR of its allowed
    distance the kernel's distance agrees to 2 um; everywhere it says collision exactly
    when coal does, and farther pairs get a lower bound, never more than coal's distance."""
    checker = CoalChecker(robot, model)
    rng = np.random.default_rng(25)
    q = rng.uniform(robot.params.lower_limits, robot.params.upper_limits, (10_000, 3))
    ours = model.distances(q)
    reference = np.array([checker.distances(pose) for pose in q])
    near = ours <= model.allowed + 0.05
    apart = near & (reference > 1e-6)
    assert apart.sum() > 10_000  # plenty of near pairs were compared
    assert np.abs(ours - reference)[apart].max() < 2e-6
    assert ((ours <= 0) == (reference <= 1e-9)).mean() > 0.9999
    assert (ours[~near] <= reference[~near] + 1e-9).all()
    ours_hit = (ours < model.allowed).any(axis=1)
    coal_hit = (reference < model.allowed).any(axis=1)
    assert 0.01 < ours_hit.mean() < 0.99 and (ours_hit != coal_hit).sum() <= 2


def _refusal(arm_params, trajectory, robot):
    with SimArm(arm_params) as arm:
        with pytest.raises(CollisionError) as caught:
            Runner(arm, robot, RunOptions()).run(trajectory)
        assert np.abs(arm.read_state().q).max() < 1e-3  # nothing was sent: the arm has not moved
    return caught.value


def test_a_movement_through_the_tablet_is_refused_with_the_time_the_pair_and_the_distance(robot):
    above = _ik(robot, [0.21, 0.0, 0.32])
    through = _ik(robot, [0.21, 0.0, 0.22], above)
    ready = CollisionModel.of(robot).world.ready
    trajectory = via_points([ready, above, through], [3.0, 2.0], rate=1000)
    error = _refusal(robot.params, trajectory, robot)
    hit = error.hit
    assert str(hit.pair) in ("pen and tablet", "forearm and tablet")
    assert 3.0 < hit.t < 5.0 and hit.distance < hit.pair.allowed
    assert "t = " in str(error) and "tablet" in str(error) and "mm" in str(error) and "has not moved" in str(error)


def test_a_movement_through_a_box_of_the_users_world_is_refused(robot, tmp_path, monkeypatch):
    mine = tmp_path / "manip3.yaml"
    text = WORLD.read_text()
    mine.write_text(
        text
        + """  - name: parts_bin
    box:
      center: {value: [-0.2, 0.0, 0.1], unit: m, source: "my bench"}
      size: {value: [0.1, 0.2, 0.2], unit: m, source: "my bench"}
"""
    )
    monkeypatch.setenv("MANIP_WORLD", str(mine))
    world = CollisionModel.of(robot).world
    assert world.source == str(mine) and world.object("parts_bin").shape == "box"
    behind = np.array([np.pi - 0.2, 0.8, -0.4])  # the column turned back, the tool out over the bin
    trajectory = via_points([np.zeros(3), [2.9, 0.8, -0.4]], [4.0], rate=1000)
    error = _refusal(robot.params, trajectory, robot)
    assert "parts_bin" in str(error.hit.pair) and error.hit.t > 0
    monkeypatch.delenv("MANIP_WORLD")
    assert CollisionModel.of(robot).first_hit(behind[None]) is None  # without the bin: clear


def _arm_with_a_column_behind(tmp_path: Path) -> Path:
    """manip3 whose column's post stands in the arm's plane, 0.12 m behind its axis."""
    folder = tmp_path / "arms"
    (folder / "worlds").mkdir(parents=True)
    text = (DESCRIPTION_DIR / "manip3.yaml").read_text()
    text = text.replace("name: manip3\n", "name: rear_post_arm\n")
    text = text.replace("[0.0, -0.065, 0.06]", "[-0.12, 0.0, 0.06]").replace(
        "[0.0, -0.065, 0.485]", "[-0.12, 0.0, 0.40]"
    )
    text = text.replace("[0.0, -0.045, 0.485]", "[-0.12, 0.0, 0.40]")
    path = folder / "rear_post_arm.yaml"
    path.write_text(text)
    shutil.copy(WORLD, folder / "worlds" / "rear_post_arm.yaml")
    world = (folder / "worlds" / "rear_post_arm.yaml").read_text().replace("robot: manip3", "robot: rear_post_arm")
    (folder / "worlds" / "rear_post_arm.yaml").write_text(world)
    return path


def test_folding_the_forearm_into_the_column_is_refused_on_an_arm_whose_column_is_in_reach(robot, tmp_path):
    """manip3's post stands beside the arm's plane (parameters.md §13): its forearm folds back
    past the column's axis freely. An arm whose post stands in the plane, behind the axis,
    has the same move refused: the forearm (or the pen) against the post."""
    folded = [0.0, 0.3, -1.8]  # the forearm pointing back, the tool 0.13 m behind the axis
    trajectory = via_points([np.zeros(3), folded], [3.0], rate=1000)
    assert CollisionModel.of(robot).check_trajectory(trajectory) is None
    rear = Robot.load(_arm_with_a_column_behind(tmp_path))
    error = _refusal(rear.params, trajectory, rear)
    assert error.hit.pair.self_collision and str(error.hit.pair) in ("post and forearm", "post and pen")


def test_an_arm_left_too_close_may_move_away_never_closer(robot):
    pressed = _ik(robot, [0.21, 0.0, 0.262])  # the pen 8 mm into the tablet: past its 3 mm
    model = CollisionModel.of(robot)
    assert model.first_hit(pressed[None]) is not None
    up = _ik(robot, [0.21, 0.0, 0.30], pressed)
    deeper = _ik(robot, [0.21, 0.0, 0.255], pressed)
    away = via_points([pressed, up], [1.0], rate=1000)
    into = via_points([pressed, deeper], [1.0], rate=1000)
    assert model.check_trajectory(away, coming_back=True) is None
    assert model.check_trajectory(into, coming_back=True) is not None
    assert model.check_trajectory(away) is not None  # unless coming back, the start itself is refused


def test_a_cartesian_jog_towards_the_tablet_stops_within_the_margin(robot):
    above = _ik(robot, [0.21, 0.0, 0.31])
    with SimArm(robot.params, q0=above) as arm:
        teacher = Teacher(arm, robot)
        result = teacher.jog_tool(2, -0.10)  # 10 cm down: 4 cm would be inside the tablet
        assert result.completed and "pen and tablet" in teacher.note
        tool = robot.fk(arm.read_state().q)
        # on the tablet, at most the pen's 3 mm give into it and the device's rounding of a pose
        # (KEEP_OUT_ROUNDING, 0.1 mm: the hold settles microns past the plan's end on the surface)
        assert 0.267 - 1e-4 <= tool[2] <= 0.2705
        model = CollisionModel.of(robot)
        pair, distance = model.closest(arm.read_state().q)  # the plan ended clear; the arm within that rounding of it
        assert distance >= pair.allowed - 1e-4, (pair, distance)
        # and towards the stand's side: the forearm stops at the 10 mm margin
        beside = _ik(robot, [0.17, -0.16, 0.24])
    with SimArm(robot.params, q0=beside) as arm:
        teacher = Teacher(arm, robot)
        teacher.jog_tool(1, 0.10)
        pair, distance = CollisionModel.of(robot).closest(arm.read_state().q)
        assert "tablet" in str(pair) and "tablet" in teacher.note
        assert 0.0095 <= distance <= 0.014, distance


def test_a_joint_jog_stops_at_the_margin_and_a_waypoint_in_collision_is_not_captured(robot):
    with SimArm(robot.params) as arm:
        teacher = Teacher(arm, robot)
        teacher.jog_joint(1, 1.2)  # the hanging arm swung out and up: into the tablet
        assert teacher.note and "tablet" in teacher.note
        pair, distance = CollisionModel.of(robot).closest(arm.read_state().q)
        assert "tablet" in str(pair) and distance >= 0.0095
        assert arm.read_state().q[1] < 1.0  # cut short of the 1.2 rad asked
    pressed = _ik(robot, [0.21, 0.0, 0.262])
    with SimArm(robot.params, q0=pressed) as arm:
        with pytest.raises(CollisionError, match="waypoint is not captured.*pen and tablet"):
            Teacher(arm, robot).capture()


def test_the_library_marks_a_movement_that_collides(robot):
    above = tuple(_ik(robot, [0.21, 0.0, 0.32]))
    through = tuple(_ik(robot, [0.21, 0.0, 0.22], np.array(above)))
    movement = Movement(
        "through",
        "manip3",
        robot.joint_names,
        waypoints=(Waypoint((0.0, 1.4, -2.4), 0.0), Waypoint(above, 2.0), Waypoint(through, 2.0)),
    )
    problem = playable_problem(movement, robot)
    assert problem is not None and "collision at t = " in problem and "tablet" in problem


@pytest.mark.parametrize(
    "change, message",
    [
        (("margin: {value: 0.010,", "margin: {value: 0.5,"), "margin: a margin of 0.5 m"),
        (("    box:\n", "    cube:\n"), "needs exactly one shape"),
        (("size: {value: [0.14, 0.14, 0.02]", "size: {value: [0.14, -0.14, 0.02]"), "must be > 0"),
        (("robot: manip3", "robot: other_arm"), "this world is for 'other_arm'"),
        (("depth: {value: 0.003,", "depth: {value: 0.05,"), "a pen gives a few millimetres"),
        (("ready: {value: [0.0, 1.4, -2.4]", "ready: {value: [0.0, 0.86, 0.0]"), "the ready pose is not clear"),
    ],
)
def test_a_malformed_world_file_is_refused_with_its_file_key_and_line(tmp_path, change, message):
    text = WORLD.read_text()
    assert change[0] in text
    bad = tmp_path / "manip3.yaml"
    bad.write_text(text.replace(change[0], change[1]))
    params = load_params("manip3")
    with pytest.raises(ParameterError, match=message) as caught:
        CollisionModel(params, read_world(bad, params))
    assert str(bad) in str(caught.value)


def test_a_world_is_bounded_by_its_objects_not_only_its_bytes(tmp_path):
    """Issue 40, 6: a legal 1 MiB world of 8,154 spheres stalled the emulator at 0.8 % of real
    time. A world holds at most MAX_OBJECTS objects (the device checks each in every tick);
    one more is refused, naming the file and the key."""
    from manip.model.world import MAX_OBJECTS

    text = WORLD.read_text()
    params = load_params("manip3")

    def with_balls(count: int) -> Path:
        balls = "".join(
            f"""  - name: ball_{i}
    sphere:
      center: {{value: [-0.3, {-0.3 + 0.03 * i:.2f}, 0.05], unit: m, source: "test"}}
      radius: {{value: 0.01, unit: m, source: "test"}}
"""
            for i in range(count)
        )
        path = tmp_path / f"world_{count}.yaml"
        path.write_text(text + balls)
        return path

    shipped = len(read_world(WORLD, params).objects)
    assert len(read_world(with_balls(MAX_OBJECTS - shipped), params).objects) == MAX_OBJECTS
    too_many = with_balls(MAX_OBJECTS - shipped + 1)
    with pytest.raises(ParameterError, match=f"at most {MAX_OBJECTS}") as caught:
        read_world(too_many, params)
    assert str(too_many) in str(caught.value) and "objects" in str(caught.value)
