"""The command line in this process: ``tvh(*args)`` runs ``tvharness.commands.main`` with
stdout and stderr captured (the same exit codes and messages as ``python -m tvharness``,
without a new interpreter per call: many refused inputs in a few seconds)."""
import contextlib
import io
import os


class Result:
    def __init__(self, returncode, stdout, stderr):
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr


def tvh(*args, cwd=None) -> Result:
    from tvharness.commands import main

    out, err = io.StringIO(), io.StringIO()
    old = os.getcwd()
    try:
        if cwd is not None:
            os.chdir(cwd)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            rc = main([str(a) for a in args])
    finally:
        os.chdir(old)
    return Result(rc, out.getvalue(), err.getvalue())
