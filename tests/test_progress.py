"""The one progress reporter: sparse lines in a log, a redrawn line on a terminal, silence when off."""

import ast
import io
from pathlib import Path

import psvs_sim
from psvs_sim.progress import Progress, note


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_a_log_gets_a_line_per_tenth_and_every_event():
    log = io.StringIO()
    with Progress("servo", 200, unit="cycles", stream=log) as bar:
        for k in range(200):
            bar.update(text=f"step {k + 1}")
            if k == 57:
                bar.note("target lost")
    lines = log.getvalue().splitlines()
    bars = [ln for ln in lines if ln.startswith("servo [")]
    assert len(bars) == 11  # the start, then each tenth
    assert bars[0].startswith("servo [" + " " * 30 + "] 0/200 cycles")
    assert bars[-1].startswith("servo [" + "#" * 30 + "] 200/200 cycles") and bars[-1].endswith("step 200")
    assert "servo: target lost" in lines and "\r" not in log.getvalue()


def test_a_terminal_gets_one_redrawn_line():
    tty = _Terminal()
    bar = Progress("evaluate", 4, done=1, unit="episodes", stream=tty)
    for _ in range(3):
        bar.update()
    bar.close()
    out = tty.getvalue()
    assert out.count("\n") == 1 and out.endswith("\n")  # one line, ended by close()
    assert "4/4 episodes" in out and out.count("\r") >= 2  # the start and the end drawn at least


def test_a_disabled_reporter_writes_nothing():
    log = io.StringIO()
    with Progress("replay", 10, stream=log, enabled=False) as bar:
        bar.update()
        bar.note("event")
    note("replay", "a report", enabled=False, stream=log)
    assert log.getvalue() == ""
    note("replay", "a report", stream=log)
    assert log.getvalue() == "replay: a report\n"


#: Modules below the CLI that may print: the reporter itself, and the kernel cache's one-line
#: warning (jit sits beside progress in the layers, so it cannot use it).
PRINTERS = {"progress.py", "jit.py"}


def _prints(path: Path) -> list[int]:
    return [node.lineno for node in ast.walk(ast.parse(path.read_text()))
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "print"]


def test_only_the_reporter_prints_below_the_cli(tmp_path):
    package = Path(psvs_sim.__file__).parent
    offenders = {str(path.relative_to(package)): _prints(path) for path in sorted(package.rglob("*.py"))
                 if path.relative_to(package).parts[0] != "cli" and str(path.relative_to(package)) not in PRINTERS}
    assert {k: v for k, v in offenders.items() if v} == {}
    planted = tmp_path / "planted.py"
    planted.write_text("import sys\n\ndef f():\n    print('stage', file=sys.stderr)\n")
    assert _prints(planted) == [4]  # the check sees a print inside a function
