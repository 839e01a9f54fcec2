"""Outputs of the commands: checked before any work, written all-or-nothing, interrupts clean
(issue 18, defects 1, 4, 5, 6 and the file mode of 12)."""

import os
import shutil
import signal
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from psvs_sim.cli import join_negative_values, main, parse_args
from psvs_sim.cli.outputs import Outputs
from psvs_sim.fileio import atomic_write_text

EXE = shutil.which("psvs-sim", path=str(Path(sys.executable).parent)) or shutil.which("psvs-sim")
ENV = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}


def _tree(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


def _refused(capsys, argv, *words):
    """``main(argv)`` exits 2 with one error line holding ``words``."""
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "error:" in err and all(w in err for w in words), err


def _record_work(monkeypatch) -> list[str]:
    """Every command's work starts by building a MuJoCo or Pinocchio model, or (tolerance) by
    the analysis itself: the names of those that were called, in order."""
    import mujoco
    import pinocchio

    import psvs_sim.perception.tolerance as tolerance

    calls: list[str] = []

    def recording(owner, name):
        original = getattr(owner, name)

        def call(*a, **k):
            calls.append(name)
            return original(*a, **k)
        return call

    for owner, name in ((mujoco.MjModel, "from_xml_path"), (mujoco.MjModel, "from_xml_string"),
                        (mujoco.MjSpec, "compile"), (pinocchio, "buildModelFromMJCF"), (tolerance, "analyse")):
        monkeypatch.setattr(owner, name, recording(owner, name))  # a plain function: called on the class, it is not bound
    return calls


def test_teach_figure_cannot_overwrite_the_path_file(tmp_path, capsys):
    # defect 1: --out t.png used to write the path, then the figure over it, and exit 0
    _refused(capsys, ["teach", "--out", str(tmp_path / "t.png")], "t.png", "overwrite")
    assert _tree(tmp_path) == []


@pytest.mark.parametrize("argv,words", [
    (["render", "--out", "{file}"], ("--out", "is a file")),
    (["replay", "{path}", "--out", "{file}"], ("--out", "is a file")),
    (["teach", "--out", "{dir}"], ("--out", "is a folder")),
    (["render", "--out", "{tmp}/r", "--save-config", "{dir}"], ("--save-config", "is a folder")),
    (["render", "--out", "{tmp}/r", "--save-config", "{tmp}/r/render.json"], ("--save-config", "overwrite")),
    (["render", "--out", "{file}/sub"], ("is a file, not a folder",)),
    (["render", "--out", "{tmp}/r", "--seed", "-1"], ("--seed", "-1")),
    (["servo", "--out", "{file}"], ("--out", "is a file")),
    (["accuracy", "--out", "{file}"], ("--out", "is a file")),
    (["demo", "--out", "{file}"], ("--out", "is a file")),
    (["edges", "--scene", "pliers", "--out", "{file}"], ("--out", "is a file")),
    (["compare", "--out", "{file}"], ("--out", "is a file")),
    (["calibrate-lut", "--sensor", "psvs", "--out", "{file}"], ("--out", "is a file")),
    (["tolerance", "--out", "{file}"], ("--out", "is a file")),
])
def test_bad_outputs_are_refused_before_any_work(tmp_path, capsys, monkeypatch, argv, words):
    # defect 4: these used to fail after the work (or half of the files), with a traceback
    (tmp_path / "a_file.txt").write_text("keep me\n")
    (tmp_path / "a_dir").mkdir()
    path = tmp_path / "p.json"
    path.write_text("{}")
    subs = {"file": tmp_path / "a_file.txt", "dir": tmp_path / "a_dir", "tmp": tmp_path, "path": path}
    before = _tree(tmp_path)
    work = _record_work(monkeypatch)
    _refused(capsys, [a.format(**subs) for a in argv], *words)
    assert work == []  # refused before any model was built: no rendering, planning, simulation or analysis
    assert _tree(tmp_path) == before and (tmp_path / "a_file.txt").read_text() == "keep me\n"


def test_a_file_beside_a_folders_own_files_is_accepted(tmp_path):
    outs = Outputs("render")
    staged = outs.folder("--out", tmp_path / "r", ("render.json",))
    cfg = outs.file("--save-config", tmp_path / "r" / "psvs.json")
    atomic_write_text(staged / "render.json", "{}\n")
    atomic_write_text(cfg, "{}\n")
    outs.commit()
    assert _tree(tmp_path) == ["r", "r/psvs.json", "r/render.json"]


def test_outputs_land_whole_or_not_at_all(tmp_path):
    outs = Outputs("replay")
    staged = outs.folder("--out", tmp_path / "out")
    atomic_write_text(staged / "tracked.csv", "t_s\n")
    assert _tree(tmp_path) != [] and not (tmp_path / "out").exists()  # only the hidden staging folder
    outs.discard()  # what an error or an interrupt between the files does
    assert _tree(tmp_path) == []
    # and into an existing folder: files are added or replaced, the others stay
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "old.txt").write_text("x")
    (tmp_path / "out" / "replay.json").write_text("old")
    outs = Outputs("replay")
    staged = outs.folder("--out", tmp_path / "out")
    atomic_write_text(staged / "replay.json", "new")
    atomic_write_text(staged / "sub" / "fig.png", "png")
    assert outs.final(staged / "sub" / "fig.png") == tmp_path / "out" / "sub" / "fig.png"
    outs.commit()
    assert _tree(tmp_path) == ["out", "out/old.txt", "out/replay.json", "out/sub", "out/sub/fig.png"]
    assert (tmp_path / "out" / "replay.json").read_text() == "new"


def test_files_get_the_umask_mode(tmp_path):
    # defect 12: mkstemp made every output 0600 whatever the umask
    old = os.umask(0o022)
    try:
        atomic_write_text(tmp_path / "a.txt", "x")
        outs = Outputs("render")
        staged = outs.folder("--out", tmp_path / "new")
        atomic_write_text(staged / "b.txt", "x")
        outs.commit()
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "a.txt").stat().st_mode) == 0o644
    assert stat.S_IMODE((tmp_path / "new").stat().st_mode) == 0o755  # mkdtemp alone gives 0700
    assert stat.S_IMODE((tmp_path / "new" / "b.txt").stat().st_mode) == 0o644


def test_negative_comma_values_are_taken_as_typed():
    # defect 5: argparse took "-25,10,..." for an option
    args = parse_args(["render", "--out", "x", "--tob-pose", "-25,10,720,-6,5,-12"])
    assert args.tob_pose == "-25,10,720,-6,5,-12"
    assert join_negative_values(["--gain", "-1", "--x", "-.5,2"]) == ["--gain", "-1", "--x=-.5,2"]
    assert join_negative_values(["-h"]) == ["-h"] and join_negative_values(["--a=b", "-1,2"]) == ["--a=b", "-1,2"]


def test_render_accepts_a_pose_with_a_leading_minus(tmp_path):
    assert main(["render", "--out", str(tmp_path / "r"), "--tob-pose", "-25,10,720,-6,5,-12", "--no-noise"]) == 0
    assert _tree(tmp_path / "r") == ["complex.png", "left.png", "render.json", "right.png"]


def _interrupt(tmp_path, sig):
    """Start ``psvs-sim teach``, send ``sig`` once it is recording, return (code, stderr)."""
    assert EXE, "psvs-sim is not installed next to this Python"
    proc = subprocess.Popen([EXE, "teach", "--out", str(tmp_path / "t.json")], stderr=subprocess.PIPE,
                            stdout=subprocess.DEVNULL, text=True, env=ENV, cwd=tmp_path)
    lines = []
    for line in proc.stderr:  # the first progress line: the run is under way
        lines.append(line)
        if line.startswith("teach ["):
            break
    # The staging folder exists while the run works: what the signal must clean up.
    assert any(p.name.startswith(".psvs-sim-teach-") for p in tmp_path.iterdir())
    proc.send_signal(sig)
    rest = proc.stderr.read()
    return proc.wait(timeout=60), rest


@pytest.mark.parametrize("sig,code,word", [(signal.SIGINT, 130, "SIGINT"), (signal.SIGTERM, 143, "SIGTERM")])
def test_an_interrupt_leaves_nothing_and_says_one_line(tmp_path, sig, code, word):
    # defect 6: a KeyboardInterrupt traceback, hidden .tmp files, a path file without its figure
    returncode, err = _interrupt(tmp_path, sig)
    assert returncode == code
    # progress lines written before the signal landed may still be in the pipe: not the interrupt's
    said = [line for line in err.strip().splitlines() if not line.startswith("teach [")]
    assert len(said) == 1 and word in said[0] and "Traceback" not in err, err
    assert _tree(tmp_path) == []
