"""The documentation quotes real output: every ``$ fieldplan ...`` sample in docs/cli.md and the
demo lines quoted in the README's caption are checked against the current code."""

from __future__ import annotations

import contextlib
import io
import os
import re
import shlex
import shutil
from pathlib import Path

import numpy as np
import pytest

from fieldplan import load_robot
from fieldplan.app import cli
from fieldplan.data import demo_urdf_path

REPO = Path(__file__).resolve().parents[1]
CLI_DOC = REPO / "docs" / "cli.md"
README = REPO / "README.md"

#: Commands whose samples are timing tables, not reproducible output.
NOT_RUN = {"bench"}


def samples(text: str) -> list[tuple[str, list[str]]]:
    """(command, expected lines) of every fenced block of ``text`` that holds ``$ fieldplan`` commands."""
    out = []
    for block in re.findall(r"^```\n(.*?)^```", text, re.M | re.S):
        command, lines = None, []
        for line in block.splitlines():
            if line.startswith("$ fieldplan "):
                if command is not None:
                    out.append((command, lines))
                command, lines = line[2:], []
            elif command is not None:
                lines.append(line)
        if command is not None:
            out.append((command, lines))
    return out


def pattern(doc_line: str) -> re.Pattern:
    """A doc line as a regex: '...' stands for anything, and times and rates for any number."""
    parts = [re.escape(p) for p in doc_line.split("...")]
    rx = ".*".join(parts)
    rx = re.sub(r"\d+\\\.\d+\\ s\b", r"[0-9.]+\\ s", rx)  # wall-clock seconds
    rx = re.sub(r"[\d,]+\\ configs/s", r"[0-9,]+\\ configs/s", rx)  # throughput
    return re.compile(rx)


class Runner:
    """Runs ``fieldplan`` command lines once each, in a folder holding the files the doc names."""

    def __init__(self, folder: Path):
        self.folder = folder
        self.cache: dict[str, list[str]] = {}
        shutil.copytree(demo_urdf_path().parent, folder, dirs_exist_ok=True)  # demo_arm.urdf, meshes, ...
        robot = load_robot(folder / "demo_arm.urdf")
        q = np.random.default_rng(0).uniform(robot.lower_limits, robot.upper_limits, (10000, robot.n_dof))
        np.save(folder / "q.npy", q)
        arm = (folder / "demo_arm.urdf").read_text().replace("<limit lower=", "<limit lowr=", 1)
        (folder / "arm.urdf").write_text(arm)

    def argv(self, command: str) -> list[str]:
        """The words after ``fieldplan``, with ``/tmp/X`` output folders moved into the folder."""
        return [self.local(w) for w in shlex.split(command)[1:]]

    def local(self, text: str) -> str:
        return text.replace("/tmp/", f"{self.folder}/")

    def lines(self, command: str) -> list[str]:
        """stderr then stdout of the command, as lines."""
        if command not in self.cache:
            stdout, stderr = io.StringIO(), io.StringIO()
            here = os.getcwd()
            os.chdir(self.folder)
            try:
                with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
                    cli.main(self.argv(command))
            finally:
                os.chdir(here)
            self.cache[command] = (stderr.getvalue() + stdout.getvalue()).splitlines()
        return self.cache[command]


@pytest.fixture(scope="module")
def runner(tmp_path_factory):
    return Runner(tmp_path_factory.mktemp("docs"))


CLI_SAMPLES = samples(CLI_DOC.read_text(encoding="utf-8"))


def test_the_cli_doc_has_samples_of_every_command():
    commands = {shlex.split(c)[1] for c, _ in CLI_SAMPLES}
    assert commands == {"demo", "info", "check", "view", "plan", "bench"}


@pytest.mark.parametrize(
    "command, expected",
    [s for s in CLI_SAMPLES if shlex.split(s[0])[1] not in NOT_RUN],
    ids=lambda v: v if isinstance(v, str) else None,
)
def test_cli_doc_sample_is_real_output(runner, command, expected):
    got = runner.lines(command)
    at = 0
    for line in expected:
        if line.strip() in ("", "..."):
            continue
        rx = pattern(runner.local(line))
        while at < len(got) and not rx.fullmatch(got[at]):
            at += 1
        assert at < len(got), f"{command!r}: no output line matches {line!r} (in order); got:\n" + "\n".join(got)
        at += 1


def test_readme_demo_caption_quotes_real_demo_output(runner):
    text = README.read_text(encoding="utf-8")
    caption = re.search(r"^\*The demo's potential landscape.*?\*$", text, re.M | re.S)
    assert caption, "the README's demo caption is missing"
    quoted = [q for q in re.findall(r"`([^`]+)`", caption.group(0)) if ": " in q]
    assert len(quoted) >= 3
    got = runner.lines("fieldplan demo --out /tmp/readme-demo")
    for q in quoted:
        assert any(q == line or line.startswith(q) for line in got), (q, got)


# ------------------------------------------------------------------ words and numbers agree

DOCS = REPO / "docs"


def test_the_cli_doc_names_the_scenarios_the_cli_accepts():
    from fieldplan.app.scenarios import scenarios

    names = [s.name for s in scenarios()]
    sentence = re.search(r"The scenarios are (.*?);", CLI_DOC.read_text(encoding="utf-8"), re.S)
    assert sentence, "docs/cli.md no longer lists the scenarios"
    assert re.findall(r"`'([^']+)'`", sentence.group(1)) == names
    table = (DOCS / "reactive.md").read_text(encoding="utf-8")
    rows = re.findall(r"^\| ([^|]+?) \| (?:yes|no)", table, re.M)
    assert rows == names


def test_the_distributed_doc_gives_the_exit_status_a_bad_job_has(tmp_path, capsys):
    text = (DOCS / "distributed.md").read_text(encoding="utf-8")
    m = re.search(r"Exit status\s+0 on success, (\d) when there is no answer \(bad usage, a bad job,", text)
    assert m, "docs/distributed.md no longer states the exit status of a bad job"
    status = cli.main(["batch", "label", str(tmp_path / "missing.urdf"), "--n", "5", "--out", str(tmp_path / "o")])
    assert "URDF" in capsys.readouterr().err
    assert int(m.group(1)) == status == 2


def test_clearance_is_defined_once_and_its_figures_agree():
    """docs/conventions.md defines clearance; the other pages link there instead of defining it,
    and the two figures of the moving demo it reconciles are those the other pages print."""
    conventions = (DOCS / "conventions.md").read_text(encoding="utf-8")
    assert "The **clearance** of a pair of bodies is their signed distance" in conventions
    for page in ("planner.md", "reactive.md", "cli.md"):
        text = (DOCS / page).read_text(encoding="utf-8")
        assert "conventions.md#clearance" in text, page
        assert "signed distance minus" not in text, page  # the old, second definition
    bound, measured = re.search(r"least certified clearance is ([\d.]+) m .*? kept ([\d.]+) m", conventions, re.S).groups()
    row = re.search(r"^\| sphere 0\.5 m/s \|.*\| ([\d.]+) m \| ([\d.]+) m \|$", (DOCS / "reactive.md").read_text(encoding="utf-8"), re.M)
    assert row and (measured, bound) == (row.group(1), row.group(2))
    assert f"min certified clearance: {bound} m" in CLI_DOC.read_text(encoding="utf-8")
