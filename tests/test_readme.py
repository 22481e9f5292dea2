"""The README is executable: every shell block in it runs as written, so it cannot drift.

Which blocks run:

- Blocks fenced ```bash (or ```sh, ```shell) are commands. Each runs as written with
  `bash -euo pipefail -c BLOCK` and must exit 0 within `TIMEOUT_S`.
- Blocks fenced ```console are transcripts: a line starting with `$ ` is a command, the lines
  after it its expected output, line by line (`...` in a line stands for any text). A command
  whose expected output is a `drfctl: error: ...` line must exit 2 with exactly that on
  stderr; any other must exit 0 with exactly that on stdout.
- Plain ``` blocks are not run: synopses with `[optional]` arguments, example output, and
  commands too slow for the suite (`drfctl paper`, already swept by `test_paper.py`; the long
  property test run; the benchmarks).

The first bash block, the quick start (a fresh venv, `pip install -e ".[test]"`, `drfctl run`,
and the test command), is skipped here: it is what `.ci/run` executes (and running the suite
from inside the suite would recurse); `test_ci_runs_the_quick_start` checks that `.ci/run`
still has each of its commands.

Every block runs in README order in one temporary folder shared by the module, as a reader
following along from the repository root would: a block may use the files an earlier one
wrote. The folder holds copies of the repository's `recordings/`, `profiles/`, `tests/data/`
and `benchmarks/`, so the blocks find them where the README says and never write into the
repository. The venv of this interpreter comes first on PATH, so `drfctl`, `python` and
`rerun` are the installed ones. One test per block, named by the README line of its fence;
running one block alone runs the blocks before it first.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
COPIED = ("recordings", "profiles", "tests/data", "benchmarks")
SHELLS = {"bash", "sh", "shell"}
TIMEOUT_S = 180


@dataclass(frozen=True)
class Block:
    line: int  # README line of the opening fence
    lang: str  # "bash", "sh", "shell" or "console"
    text: str

    @property
    def id(self) -> str:
        return f"README.md:{self.line}"


def readme_blocks(text: str) -> list[Block]:
    """The fenced blocks of `text` marked as shell commands or console transcripts."""
    blocks, lang, start, body = [], None, 0, []
    for number, line in enumerate(text.splitlines(), start=1):
        if lang is None:
            m = re.match(r"^```\s*(\S*)", line)
            if m:
                lang, start, body = m.group(1).lower(), number, []
        elif line.startswith("```"):
            if lang in SHELLS or lang == "console":
                blocks.append(Block(start, lang, "\n".join(body) + "\n"))
            lang = None
        else:
            body.append(line)
    assert lang is None, f"README.md:{start}: unclosed code block"
    return blocks


@dataclass(frozen=True)
class Step:
    command: str
    expected: list[str]


def transcript(text: str) -> list[Step]:
    """`$ command` lines and the output lines that follow each."""
    steps: list[Step] = []
    for line in text.splitlines():
        if line.startswith("$ "):
            steps.append(Step(line[2:], []))
        else:
            assert steps, f"output before the first command: {line!r}"
            steps[-1].expected.append(line)
    return steps


def matches(expected: list[str], actual: str) -> bool:
    lines = actual.splitlines()
    if len(lines) != len(expected):
        return False
    return all(
        re.fullmatch(".*".join(map(re.escape, want.split("..."))), got)
        for want, got in zip(expected, lines, strict=True)
    )


BLOCKS = readme_blocks(README.read_text())
QUICK_START = next(b for b in BLOCKS if b.lang in SHELLS)


def shell(command: str, cwd: Path, env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        ["bash", "-euo", "pipefail", "-c", command],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
    )


def report(block: Block, proc: subprocess.CompletedProcess[str], why: str) -> str:
    return (
        f"{block.id}: {why}\n--- block ---\n{block.text}--- stderr ---\n{proc.stderr}"
        f"--- stdout (last 2000 characters) ---\n{proc.stdout[-2000:]}"
    )


def run_block(block: Block, cwd: Path, env: dict[str, str]) -> None:
    if block.lang in SHELLS:
        proc = shell(block.text, cwd, env)
        assert proc.returncode == 0, report(block, proc, f"exit code {proc.returncode}")
        return
    for step in transcript(block.text):
        proc = shell(step.command, cwd, env)
        what = f"$ {step.command}"
        if step.expected and step.expected[0].startswith("drfctl: error: "):
            assert proc.returncode == 2, report(block, proc, f"{what}: exit {proc.returncode}")
            assert matches(step.expected, proc.stderr), report(block, proc, f"{what}: stderr")
        else:
            assert proc.returncode == 0, report(block, proc, f"{what}: exit {proc.returncode}")
            assert matches(step.expected, proc.stdout), report(block, proc, f"{what}: stdout")


class Reader:
    """One folder where the blocks run in README order, each at most once."""

    def __init__(self, cwd: Path, home: Path):
        self.cwd = cwd
        for name in COPIED:
            shutil.copytree(ROOT / name, cwd / name, symlinks=True)
        bin_dir = str(Path(sys.executable).parent)
        self.env = {
            **os.environ,
            "PATH": bin_dir + os.pathsep + os.environ.get("PATH", ""),
            "VIRTUAL_ENV": sys.prefix,
            "HOME": str(home),
            "RERUN_ANALYTICS": "0",
            "MPLBACKEND": "Agg",
            "PYTHONDONTWRITEBYTECODE": "1",
        }
        self.env.pop("PYTHONHOME", None)
        self.done: dict[int, str | None] = {}  # block line -> failure, or None if it passed

    def run_through(self, block: Block) -> None:
        for earlier in BLOCKS[: BLOCKS.index(block)]:
            if earlier is QUICK_START or earlier.line in self.done:
                continue
            self.attempt(earlier)
            if self.done[earlier.line] is not None:
                pytest.fail(f"{block.id} not run: the earlier block {earlier.id} failed")
        self.attempt(block)
        if self.done[block.line] is not None:
            pytest.fail(self.done[block.line], pytrace=False)

    def attempt(self, block: Block) -> None:
        if block.line in self.done:
            return
        try:
            run_block(block, self.cwd, self.env)
        except AssertionError as e:
            self.done[block.line] = str(e)
        except subprocess.TimeoutExpired as e:
            self.done[block.line] = f"{block.id}: over {TIMEOUT_S} s\n{block.text}{e.stderr}"
        else:
            self.done[block.line] = None


@pytest.fixture(scope="module")
def reader(tmp_path_factory) -> Reader:
    return Reader(tmp_path_factory.mktemp("readme"), tmp_path_factory.mktemp("home"))


def test_the_readme_has_shell_blocks_and_a_quick_start():
    assert QUICK_START.line < 30 and ".venv/bin/python -m pytest" in QUICK_START.text
    assert sum(b.lang in SHELLS for b in BLOCKS) >= 4
    assert sum(b.lang == "console" for b in BLOCKS) >= 2


def test_ci_runs_the_quick_start():
    """Each command of the quick start is a line of `.ci/run` (up to `--quiet`)."""
    lines = (ROOT / ".ci/run").read_text().splitlines()
    ci = [line.replace(" --quiet", "").strip() for line in lines]
    for command in re.split(r"&&|\n", QUICK_START.text):
        if command.strip():
            assert command.strip() in ci, f".ci/run does not run `{command.strip()}`"


def heading_anchors(text: str) -> set[str]:
    """The anchors GitHub gives the headings of ``text`` (outside code blocks): lowercased,
    every character but letters, digits, spaces, hyphens and underscores dropped, spaces
    made hyphens; a repeated anchor gets -1, -2, ... in order."""
    anchors: set[str] = set()
    fenced = False
    for line in text.splitlines():
        if line.startswith("```"):
            fenced = not fenced
        m = None if fenced else re.match(r"^#{1,6} (.*)$", line)
        if m:
            base = re.sub(r"[^\w\- ]", "", m.group(1).strip().lower()).replace(" ", "-")
            anchor, n = base, 0
            while anchor in anchors:
                n += 1
                anchor = f"{base}-{n}"
            anchors.add(anchor)
    return anchors


def test_heading_anchors_follow_githubs_rule():
    text = "# A `b`: c\n## Logs, replay: `--out`\n```\n# not a heading\n```\n## A `b`: c\n"
    assert heading_anchors(text) == {"a-b-c", "logs-replay---out", "a-b-c-1"}


def test_every_link_within_the_readme_names_a_heading():
    text = README.read_text()
    anchors = heading_anchors(text)
    links = re.findall(r"\]\(#([^)\s]+)\)", text)
    assert links, "the README links to its own sections"
    missing = sorted({link for link in links if link not in anchors})
    assert not missing, f"README.md links to sections it does not have: {missing}"


@pytest.mark.parametrize("block", BLOCKS, ids=[b.id for b in BLOCKS])
def test_readme_block(block: Block, reader: Reader):
    if block is QUICK_START:
        pytest.skip("the quick start is what .ci/run executes (install, drfctl run, the suite)")
    reader.run_through(block)
