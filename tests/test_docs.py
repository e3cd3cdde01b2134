"""Words and numbers agree: what the docs say about the CLI, its exit status and clearance is what
the code does (tests/test_doc_commands.py runs every documented command and snippet)."""

from __future__ import annotations

import re
from pathlib import Path

from fieldplan.app import cli

REPO = Path(__file__).resolve().parents[1]
CLI_DOC = REPO / "docs" / "cli.md"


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
    from fieldplan.app.commands.demo import DEFAULT_SCENARIO

    row = re.search(rf"^\| {re.escape(DEFAULT_SCENARIO)} \|.*\| ([\d.]+) m \| ([\d.]+) m \|$",
                    (DOCS / "reactive.md").read_text(encoding="utf-8"), re.M)
    assert row and (measured, bound) == (row.group(1), row.group(2))
    assert f"min certified clearance: {bound} m" in CLI_DOC.read_text(encoding="utf-8")
