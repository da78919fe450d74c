import subprocess
import sys


from tvharness import cli


def test_subcommand_registry_lists_every_command():
    assert cli.SUBCOMMANDS == ["manoeuvres", "validate", "generate", "borealtc", "sweep", "bench", "linearize", "track",
                               "track-study", "import", "calibrate", "calibrate-table", "crossval", "crossval-table",
                               "export-fmu", "export-ssp",
                               "crosscheck"]
    p = cli.build_parser()
    choices = p._subparsers._group_actions[0].choices
    assert sorted(choices) == sorted(cli.SUBCOMMANDS)


def test_missing_dependency_inside_a_subcommand_is_not_swallowed():
    """The subcommands are imported statically: a broken one stops the CLI with its ImportError
    (it used to be skipped when the module itself was missing)."""
    code = ("import sys; sys.modules['tvharness.sweep'] = None\n"
            "try:\n    import tvharness.cli\nexcept ImportError as e:\n    print('ImportError', e)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.startswith("ImportError") and "tvharness.sweep" in r.stdout, r


def test_python_m_help():
    r = subprocess.run([sys.executable, "-m", "tvharness", "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "validate" in r.stdout and "manoeuvres" in r.stdout
