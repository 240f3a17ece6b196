"""The `manip` command as a user runs it: a real subprocess, real exit codes."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest


def manip(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "manip_apps.cli", *args], capture_output=True, text=True, timeout=120)


def test_help_lists_the_commands():
    result = manip("--help")
    assert result.returncode == 0
    for command in ("info", "urdf", "fk", "ik"):
        assert command in result.stdout


def test_urdf_check_passes_on_the_committed_files():
    result = manip("urdf", "--check")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "manip3.urdf" in result.stdout and "test_rig.urdf" in result.stdout


@pytest.mark.slow
def test_fk_and_ik_round_trip_through_json():
    fk = json.loads(manip("fk", "0.3", "0.8", "-0.9", "--json").stdout)
    ik = json.loads(manip("ik", *map(str, fk["tool_point"]), "--near", "0.3", "0.8", "-0.9", "--json").stdout)
    assert ik["success"] and max(abs(a - b) for a, b in zip(ik["q"], [0.3, 0.8, -0.9])) < 1e-9


def test_ik_unreachable_exits_1_with_a_reason():
    result = manip("ik", "1", "0", "0")
    assert result.returncode == 1 and "out of reach" in result.stderr


@pytest.mark.slow
def test_bad_numbers_and_bad_files_get_clear_errors(tmp_path):
    result = manip("fk", "0", "x", "0")
    assert result.returncode != 0 and "must be numbers" in result.stderr
    bad = tmp_path / "bad.yaml"
    bad.write_text("schema_version: 1\nname: x\n")
    result = manip("info", "--robot", str(bad))
    assert result.returncode == 2 and "bad.yaml" in result.stderr and "missing key" in result.stderr


def test_info_shows_provenance():
    result = manip("info", "--sources")
    assert result.returncode == 0 and "Table 19" in result.stdout and "(estimated)" in result.stdout


def test_every_subcommand_documents_its_actions_and_arguments():
    """`manip X --help` lists every action with a line, and every argument says what it is."""
    import argparse

    from manip_apps.cli import build_parser

    missing = []

    def walk(parser: argparse.ArgumentParser, path: str) -> None:
        for action in parser._actions:  # argparse keeps no public list of them
            if isinstance(action, argparse._HelpAction):
                continue
            if isinstance(action, argparse._SubParsersAction):
                helps = {a.dest: a.help for a in action._choices_actions}
                for name, sub in action.choices.items():
                    if not helps.get(name):
                        missing.append(f"{path} {name} (no line in {path} --help)")
                    walk(sub, f"{path} {name}")
            elif not action.help:
                missing.append(f"{path} {'/'.join(action.option_strings) or action.dest}")

    walk(build_parser(), "manip")
    assert not missing, missing


def test_every_command_names_the_feedforward_alike():
    """Issue 27, 4.5: goto said --controller none|static|dynamic and play --controller pid|ff.
    Now each takes --feedforward none|static|dynamic (and the older words, as before)."""
    from manip.control.feedforwards import feedforward_of
    from manip_apps import cli

    parser = cli.build_parser()
    for command in (["goto", "0", "0", "0"], ["play", "demo_wave"], ["tune"]):
        for word in ("none", "static", "dynamic"):
            assert feedforward_of(parser.parse_args([*command, "--feedforward", word]).feedforward) == word
    assert feedforward_of(parser.parse_args(["play", "demo_wave", "--controller", "pid"]).feedforward) == "none"
    assert feedforward_of(parser.parse_args(["goto", "0", "0", "0", "--controller", "ff"]).feedforward) == "dynamic"
