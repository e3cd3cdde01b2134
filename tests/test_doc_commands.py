"""Every documented command and snippet runs, and prints what the text says it prints.

Each fenced block of README.md and docs/*.md is one test case:

* ``bash`` / ``sh`` / ``shell`` / ``console`` blocks run as one ``bash -e`` script in a work
  folder (every command must exit 0);
* blocks holding ``$ command`` lines (shell-prompt blocks) run each command and check the lines
  quoted after it against its stderr then stdout, in order (``...`` stands for anything, times in
  s and rates in configs/s for any number); the exit status is not checked there, since samples
  show failures too;
* ``python`` blocks run in one namespace per document, in document order (a block that guards
  with ``if __name__ == "__main__":`` runs as a script of its own, in a new interpreter, since that
  is what the guard is for); a ``print(...)  # -> TEXT`` line says it prints TEXT (whitespace-collapsed).

Placeholders are the files they stand for (:data:`FILES`, :data:`PYTHON_FILES`): ``panda.urdf`` the
example-robot-data Panda, ``robot.urdf`` / ``scene.yaml`` / ``request.yaml`` the bundled demo arm and
its problem (``fieldplan.data``), ``problems.tar.bz2`` the MotionBenchMaker archive, ``/tmp/X`` a
folder of the work folder, which also holds the demo's files under their own names and
``scene0001.yaml`` / ``request0001.yaml`` (MotionBenchMaker's box/0001); each document has a
work folder of its own, as a reader following one page would. Names a snippet uses
without defining them are given by :data:`GIVEN` (per document), and a ``while True:`` control
loop runs three ticks.

An HTML comment on the line before a block changes what is run, visibly in the source:
``<!-- doc-test: skip (REASON) -->`` skips the block, saying why (an install, a remote cluster, a
benchmark of minutes); ``<!-- doc-test: instead `COMMAND` (REASON) -->`` runs COMMAND in its place
(the README's first command, whose install is this test environment's own, runs as the demo).
"""

from __future__ import annotations

import ast
import builtins
import contextlib
import functools
import io
import os
import re
import shlex
import shutil
import subprocess
import sys
import tarfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from conftest import MBM_ARCHIVE

from fieldplan.data import demo_request_path, demo_scene_path, demo_srdf_path, demo_urdf_path
from fieldplan.robot.example_robots import robot_files, robots_dir

REPO = Path(__file__).resolve().parents[1]
DOCS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
SHELL_LANGUAGES = {"bash", "sh", "shell", "console"}
#: How long one block may take before it counts as hung [s] (not a speed check).
HANG_LIMIT = 600


@dataclass(frozen=True)
class Block:
    doc: str  # path relative to the repository
    line: int  # of the opening fence
    kind: str  # "shell", "prompt" or "python"
    text: str
    note: str | None  # the doc-test annotation, without "doc-test:"

    @property
    def id(self) -> str:
        return f"{self.doc}:{self.line}"


def read_blocks(path: Path) -> list[Block]:
    text = path.read_text(encoding="utf-8")
    out = []
    for m in re.finditer(r"^```(\w*)\n(.*?)^```", text, re.M | re.S):
        lang, body = m.group(1), m.group(2)
        prompt = re.search(r"^\$ ", body, re.M) is not None
        if lang == "python":
            kind = "python"
        elif prompt and (lang in SHELL_LANGUAGES or lang == ""):
            kind = "prompt"
        elif lang in SHELL_LANGUAGES:
            kind = "shell"
        else:
            continue
        before = text[: m.start()].rstrip().rsplit("\n", 1)[-1]
        note = re.fullmatch(r"<!-- doc-test: (.*) -->", before.strip())
        out.append(Block(str(path.relative_to(REPO)), text[: m.start()].count("\n") + 1, kind, body,
                         note.group(1) if note else None))
    return out


BLOCKS = [b for doc in DOCS for b in read_blocks(doc)]


# ------------------------------------------------------------------ the files placeholders stand for


def _panda() -> tuple[Path, Path] | None:
    return robot_files("panda") if robots_dir() is not None else None


def _files() -> dict[str, Path | None]:
    panda = _panda()
    return {
        "panda_description/urdf/panda.urdf": panda and panda[0],
        "panda_description/srdf/panda.srdf": panda and panda[1],
        "../shared/benchmarks/mbm_panda/problems.tar.bz2": MBM_ARCHIVE,
        "panda.urdf": panda and panda[0],
        "panda.srdf": panda and panda[1],
        "problems.tar.bz2": MBM_ARCHIVE,
        "robot.urdf": demo_urdf_path(),
        "robot.srdf": demo_srdf_path(),
        "scene.yaml": demo_scene_path(),
        "request.yaml": demo_request_path(),
    }


#: Placeholder -> file, in shell commands and Python string literals (None: not installed here).
FILES = _files()
#: Python only: the reactive page's ``arm.urdf`` is the demo arm (in the shell examples of
#: docs/cli.md, ``arm.urdf`` is the demo arm with a typo, a file of the work folder).
PYTHON_FILES = {"arm.urdf": demo_urdf_path(), "arm.srdf": demo_srdf_path()}


def _placeholder(name: str) -> re.Pattern:
    return re.compile(r"(?<![\w./-])" + re.escape(name) + r"(?![\w.-])")


def substitute(text: str, files: dict[str, Path | None], folder: Path) -> str:
    """``text`` with every placeholder replaced by its file and ``/tmp/`` by the work folder;
    skips the test when a file it needs is not installed here. ``/tmp/`` goes first: the files
    themselves may lie under /tmp (CI's environment does)."""
    text = text.replace("/tmp/", f"{folder}/")
    for name, path in files.items():
        rx = _placeholder(name)
        if rx.search(text):
            if path is None:
                pytest.skip(f"{name!r} stands for a file not present here (example-robot-data, or the "
                            "MotionBenchMaker archive: set FIELDPLAN_MBM_ARCHIVE)")
            text = rx.sub(lambda _: str(path), text)
    return text


@pytest.fixture(scope="module")
def folders(tmp_path_factory) -> dict[str, Path]:
    """Document -> its work folder (made on first use)."""
    return _Folders(tmp_path_factory)


class _Folders(dict):
    def __init__(self, factory):
        super().__init__()
        self.factory = factory

    def __missing__(self, doc: str) -> Path:
        self[doc] = work_folder(self.factory.mktemp(Path(doc).stem))
        return self[doc]


@functools.lru_cache(maxsize=1)
def _mbm_box_0001() -> dict[str, bytes]:
    """MotionBenchMaker's box/0001 as ``scene0001.yaml`` / ``request0001.yaml`` (none without the archive)."""
    if MBM_ARCHIVE is None:
        return {}
    out, wanted = {}, {"problems/box_panda/scene0001.yaml", "problems/box_panda/request0001.yaml"}
    with tarfile.open(MBM_ARCHIVE) as tar:
        for member in tar:
            if member.name in wanted:
                out[Path(member.name).name] = tar.extractfile(member).read()
                if len(out) == len(wanted):
                    break
    return out


def work_folder(folder: Path) -> Path:
    """A work folder: the demo's files under their own names, the typo'd ``arm.urdf``, ``q.npy``
    (docs/cli.md) and MotionBenchMaker's box/0001 as ``scene0001.yaml`` / ``request0001.yaml``."""
    from fieldplan import load_robot

    shutil.copytree(demo_urdf_path().parent, folder, dirs_exist_ok=True)
    robot = load_robot(folder / "demo_arm.urdf")
    q = np.random.default_rng(0).uniform(robot.lower_limits, robot.upper_limits, (10000, robot.n_dof))
    np.save(folder / "q.npy", q)
    arm = (folder / "demo_arm.urdf").read_text().replace("<limit lower=", "<limit lowr=", 1)
    (folder / "arm.urdf").write_text(arm)
    for name, data in _mbm_box_0001().items():
        (folder / name).write_bytes(data)
    return folder


def environment() -> dict[str, str]:
    """This interpreter's ``fieldplan`` and ``python`` first on PATH."""
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    return env


# ------------------------------------------------------------------ shell


def prompt_commands(text: str) -> list[tuple[str, list[str]]]:
    """(command, quoted output lines) of every ``$ `` line of a block (``\\`` continues a line)."""
    out: list[tuple[str, list[str]]] = []
    lines = text.splitlines()
    k = 0
    while k < len(lines):
        if lines[k].startswith("$ "):
            command = lines[k][2:]
            while command.endswith("\\") and k + 1 < len(lines):
                k += 1
                command = command[:-1] + " " + lines[k].strip()
            out.append((command, []))
        elif out:
            out[-1][1].append(lines[k])
        k += 1
    return out


def pattern(doc_line: str) -> re.Pattern:
    """A quoted line as a regex: '...' stands for anything, and times and rates for any number."""
    rx = ".*".join(re.escape(p) for p in doc_line.split("..."))
    rx = re.sub(r"\d+\\\.\d+\\ s\b", r"[0-9.]+\\ s", rx)  # wall-clock seconds
    rx = re.sub(r"[\d,]+\\ configs/s", r"[0-9,]+\\ configs/s", rx)  # throughput
    return re.compile(rx)


def run_shell(script: str, folder: Path) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", "-e", "-c", script], cwd=folder, env=environment(), capture_output=True,
                          text=True, timeout=HANG_LIMIT)


def assert_quoted(command: str, expected: list[str], got: list[str]) -> None:
    at = 0
    for line in expected:
        if line.strip() in ("", "..."):
            continue
        rx = pattern(line)
        while at < len(got) and not rx.fullmatch(got[at]):
            at += 1
        assert at < len(got), f"{command!r}: no output line matches {line!r} (in order); got:\n" + "\n".join(got)
        at += 1


#: Output of the commands run so far, for the README caption's quotes.
OUTPUT: dict[str, list[str]] = {}


def check_shell(block: Block, folder: Path) -> None:
    if block.kind == "prompt":
        for command, expected in prompt_commands(block.text):
            done = run_shell(substitute(command, FILES, folder), folder)
            got = (done.stderr + done.stdout).splitlines()
            assert "Traceback" not in done.stderr, f"{command!r}:\n{done.stderr}"
            assert_quoted(command, [line.replace("/tmp/", f"{folder}/") for line in expected], got)
        return
    script = block.text
    if block.note and block.note.startswith("instead "):
        script = re.match(r"instead `([^`]+)`", block.note).group(1)
    done = run_shell(substitute(script, FILES, folder), folder)
    assert done.returncode == 0, f"{block.id} exited {done.returncode}:\n{done.stdout}\n{done.stderr}"
    OUTPUT[block.id] = (done.stderr + done.stdout).splitlines()


# ------------------------------------------------------------------ python


def _panda_robot():
    from fieldplan import load_robot

    return load_robot(_panda()[0])


def _panda_q(k: int = 0) -> np.ndarray:
    """A free Panda configuration (the SRDF's 'ready' pose, the fingers half open), its arm joints
    nudged by 0.05 k rad."""
    return np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785, 0.02]) + np.r_[np.full(7, 0.05 * k), 0.0]


def _demo_start() -> np.ndarray:
    from fieldplan.app.scenarios import START

    return np.array(START)


def _demo_goal() -> np.ndarray:
    from fieldplan.app.scenarios import GOAL

    return np.array(GOAL)


#: Per document, what its snippets use without defining it: name -> f(namespace).
GIVEN = {
    "README.md": {
        "q": lambda ns: _panda_q(),
        "q_goal": lambda ns: _panda_q(1),
        "obstacles": lambda ns: np.array([_panda_q(2), _panda_q(-2)]),
        "thetalist": lambda ns: _panda_q(),
        "Q": lambda ns: np.array([_panda_q(k) for k in range(-3, 4)]),
        "buf": lambda ns: np.empty((7, len(_panda_robot().links), 4, 4)),
        "start": lambda ns: ns["req"].start,
        "goal": lambda ns: ns["req"].goal,
        "points": lambda ns: np.random.default_rng(0).uniform(-1, 1, (1000, 3)) + (3.0, 0.0, 0.0),
    },
    "docs/robots.md": {"q": lambda ns: _panda_q()},
    "docs/scene.md": {"robot": lambda ns: _panda_robot()},
    "docs/reactive.md": {
        "goal_q": lambda ns: _demo_goal(),
        "q_measured": lambda ns: _demo_start(),
        "ball_position": lambda ns: lambda: (1.2, 0.0, 0.12),
        "send": lambda ns: lambda q, velocity: None,
        "points": lambda ns: np.random.default_rng(0).uniform(-0.2, 0.2, (500, 3)) + (1.5, 0.0, 0.5),
        "sensor_points": lambda ns: lambda: ns["points"] + 0.01,
    },
}


def python_source(block: Block, folder: Path) -> str:
    src = substitute(block.text, {**FILES, **PYTHON_FILES}, folder)
    return re.sub(r"^(\s*)while True:", r"\1for _tick in range(3):", src, flags=re.M)


def used_names(src: str) -> set[str]:
    """Names ``src`` reads that it never binds (nor does Python)."""
    tree = ast.parse(src)
    loaded, bound = set(), set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Name):
            (loaded if isinstance(node.ctx, ast.Load) else bound).add(node.id)
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            bound.update((a.asname or a.name).split(".")[0] for a in node.names)
        elif isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            bound.add(node.name)
        elif isinstance(node, ast.arg):
            bound.add(node.arg)
    return loaded - bound - set(dir(builtins))


def expected_prints(src: str) -> list[str]:
    """What ``print(...)  # -> TEXT`` lines say they print, in order."""
    return [" ".join(m.group(1).split()) for m in re.finditer(r"^\s*print\(.*\)\s+# -> (.+)$", src, re.M)]


#: Per document: its namespace and how many of its Python blocks have run in it.
SESSIONS: dict[str, tuple[dict, list[int]]] = {}


def run_python(block: Block, folder: Path) -> list[str]:
    src = python_source(block, folder)
    if is_script(block):
        script = folder / f"snippet_{Path(block.doc).stem}_{block.line}.py"
        script.write_text(src)
        done = subprocess.run([sys.executable, script.name], cwd=folder, env=environment(), capture_output=True,
                              text=True, timeout=HANG_LIMIT)
        assert done.returncode == 0, f"{block.id} as a script exited {done.returncode}:\n{done.stderr}"
        return done.stdout.splitlines()
    ns, _ = SESSIONS.setdefault(block.doc, ({"__name__": "__doc_snippet__"}, []))
    given = GIVEN.get(block.doc, {})
    for name in sorted(used_names(src) - set(ns)):
        assert name in given, f"{block.id} uses {name!r}, which it does not define: add it to GIVEN"
        ns[name] = given[name](ns)
    stdout = io.StringIO()
    here = os.getcwd()
    os.chdir(folder)
    try:
        with contextlib.redirect_stdout(stdout):
            exec(compile(src, block.id, "exec"), ns)
    finally:
        os.chdir(here)
    return stdout.getvalue().splitlines()


def is_script(block: Block) -> bool:
    return 'if __name__ == "__main__":' in block.text


def check_python(block: Block, folder: Path) -> None:
    earlier = [] if is_script(block) else [
        b for b in BLOCKS if b.doc == block.doc and b.kind == "python" and b.line < block.line
        and b.note is None and not is_script(b)]
    _, ran = SESSIONS.setdefault(block.doc, ({"__name__": "__doc_snippet__"}, []))
    for b in earlier:  # a block runs after the blocks before it, also when selected alone
        if b.line not in ran:
            run_python(b, folder)
            ran.append(b.line)
    got = [" ".join(line.split()) for line in run_python(block, folder)]
    ran.append(block.line)
    at = 0
    for want in expected_prints(block.text):
        while at < len(got) and got[at] != want:
            at += 1
        assert at < len(got), f"{block.id}: prints {got}, the text says {want!r}"
        at += 1


# ------------------------------------------------------------------ the tests


@pytest.mark.parametrize("block", BLOCKS, ids=lambda b: b.id)
def test_documented_block_runs_and_prints_what_the_text_says(block, folders):
    folder = folders[block.doc]
    if block.note and block.note.startswith("skip"):
        pytest.skip(f"{block.id}: {block.note}")
    assert block.note is None or block.note.startswith("instead `"), f"{block.id}: unknown note {block.note!r}"
    if block.kind == "python":
        check_python(block, folder)
    else:
        check_shell(block, folder)


def test_the_docs_hold_every_kind_of_block_and_few_skips():
    kinds = {b.kind for b in BLOCKS}
    assert kinds == {"shell", "prompt", "python"}
    skipped = [b.id for b in BLOCKS if b.note and b.note.startswith("skip")]
    assert len(skipped) <= len(BLOCKS) // 4, skipped
    assert all(re.fullmatch(r"skip \(.+\)|instead `[^`]+` \(.+\)", b.note) for b in BLOCKS if b.note)


def test_the_cli_doc_has_a_sample_of_every_command():
    cli_doc = [b for b in BLOCKS if b.doc == "docs/cli.md" and b.kind == "prompt"]
    commands = {shlex.split(c)[1] for b in cli_doc for c, _ in prompt_commands(b.text)}
    assert commands == {"demo", "info", "check", "view", "plan", "bench"}


def test_readme_demo_caption_quotes_real_demo_output(folders):
    """The caption under the README's figure quotes lines the demo prints (its first command,
    run by the block test as the demo)."""
    first = BLOCKS[0]
    assert first.doc == "README.md" and "fieldplan demo" in first.text
    if first.id not in OUTPUT:
        check_shell(first, folders[first.doc])
    text = (REPO / "README.md").read_text(encoding="utf-8")
    caption = re.search(r"^\*The demo's potential landscape.*?\*$", text, re.M | re.S)
    assert caption, "the README's demo caption is missing"
    quoted = [q for q in re.findall(r"`([^`]+)`", caption.group(0)) if ": " in q]
    assert len(quoted) >= 3
    got = OUTPUT[first.id]
    for q in quoted:
        assert any(line.startswith(q) for line in got), (q, got)
