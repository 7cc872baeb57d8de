"""Every command the user guide shows runs, so the documents and the program cannot disagree.

README.md, validation/README.md and every page of docs/ are parsed as CommonMark (markdown-it-py). Each fenced block
whose info string is `sh` is a command block: the blocks of one page run in order, in one
scratch folder of that page, with `bash -euo pipefail`. The scratch folder holds links to the
repository's data/, models/, trajectories/, deploy/, bench/, validation/, docs/ and examples/, as a user's
checkout has them, `regolith` on the PATH is the binary under test ($REGOLITH_BIN) and
`python3` is the test environment's interpreter.

A block may be preceded by HTML comments (invisible when the page is read) that say how CI runs
it:
- `<!-- ci: not run: REASON -->`: not run; the reason is required and printed.
- `<!-- ci: replace "OLD" "NEW" -->`: run with OLD replaced by NEW (smaller sizes, fewer
  frames); OLD must occur in the block, so a stale marker fails.
- `<!-- ci: exit N -->`: the block must end with exit status N (an example of a refusal).

Other fenced blocks must name their language (`toml`, `text`, `csv`, `python`, ...), and an
indented code block is refused: a command cannot hide in a block that nothing runs.
"""
from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from markdown_it import MarkdownIt

ROOT = Path(__file__).resolve().parents[2]
LINKED = ("data", "models", "trajectories", "deploy", "bench", "validation", "docs", "examples")
MARKER = re.compile(r"<!--\s*ci:\s*(.*?)\s*-->", re.S)
TIMEOUT_S = 900


def pages() -> list[Path]:
    return [ROOT / "README.md", ROOT / "validation" / "README.md"] + sorted((ROOT / "docs").rglob("*.md"))


@dataclass
class Block:
    page: Path
    line: int                      # 1-based line of the opening fence
    text: str
    replacements: list[tuple[str, str]] = field(default_factory=list)
    not_run: str | None = None
    exit_status: int = 0

    def where(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line}"


def parse_marker(body: str, block: Block) -> None:
    if body.startswith("not run:"):
        reason = body[len("not run:"):].strip()
        if not reason:
            raise ValueError(f"{block.where()}: `ci: not run:` needs a reason")
        block.not_run = reason
    elif body.startswith("replace "):
        parts = shlex.split(body[len("replace "):])
        if len(parts) != 2:
            raise ValueError(f"{block.where()}: `ci: replace` takes \"OLD\" \"NEW\", got {body!r}")
        block.replacements.append((parts[0], parts[1]))
    elif body.startswith("exit "):
        block.exit_status = int(body.split()[1])
    else:
        raise ValueError(f"{block.where()}: unknown CI marker {body!r}")


def blocks_of(page: Path) -> tuple[list[Block], list[str]]:
    """The page's command blocks, and the problems found (untagged or indented code blocks)."""
    tokens = MarkdownIt("commonmark").parse(page.read_text())
    found, problems = [], []
    pending: list[str] = []
    for tok in tokens:
        if tok.type == "html_block":
            pending += MARKER.findall(tok.content)
            continue
        if tok.type == "code_block":
            problems.append(f"{page.relative_to(ROOT)}:{tok.map[0] + 1}: indented code block: fence it and "
                            "name its language (`sh` for commands, which CI then runs)")
        elif tok.type == "fence":
            info = tok.info.strip().split()[0] if tok.info.strip() else ""
            if not info:
                problems.append(f"{page.relative_to(ROOT)}:{tok.map[0] + 1}: fenced block without a language")
            elif info == "sh":
                b = Block(page, tok.map[0] + 1, tok.content)
                for m in pending:
                    parse_marker(m, b)
                found.append(b)
            elif pending:
                problems.append(f"{page.relative_to(ROOT)}:{tok.map[0] + 1}: CI marker before a `{info}` block")
        elif pending and tok.block and tok.nesting >= 0:
            problems.append(f"{page.relative_to(ROOT)}:{tok.map[0] + 1}: CI marker not followed by a command block")
        if tok.block and tok.nesting >= 0:
            pending = []
    return found, problems


def test_every_code_block_is_fenced_and_named():
    problems = [p for page in pages() for p in blocks_of(page)[1]]
    assert not problems, "\n".join(problems)


def scratch_for(page: Path, tmp_root: Path) -> Path:
    d = tmp_root / page.relative_to(ROOT).with_suffix("").as_posix().replace("/", "-")
    d.mkdir(parents=True, exist_ok=True)
    for name in LINKED:
        link = d / name
        if not link.exists():
            link.symlink_to(ROOT / name)
    return d


def environment(tmp_root: Path) -> dict[str, str]:
    binary = Path(os.environ.get("REGOLITH_BIN", ROOT / "target" / "release" / "regolith")).resolve()
    if not binary.is_file():
        pytest.fail(f"no regolith binary at {binary}: build it (cargo build --release) or set REGOLITH_BIN")
    bindir = tmp_root / "bin"
    bindir.mkdir(exist_ok=True)
    link = bindir / "regolith"
    if not link.exists():
        link.symlink_to(binary)
    # A wrapper, not a link: the interpreter finds its environment (pyvenv.cfg) from the path
    # it is started by.
    for name in ("python3", "python"):
        wrapper = bindir / name
        wrapper.write_text(f'#!/bin/sh\nexec "{sys.executable}" "$@"\n')
        wrapper.chmod(0o755)
    env = dict(os.environ)
    env["PATH"] = f"{bindir}:{env['PATH']}"
    env["REGOLITH_BIN"] = str(binary)
    env.pop("PYTHONPATH", None)
    return env


@pytest.mark.parametrize("page", pages(), ids=lambda p: str(p.relative_to(ROOT)))
def test_the_commands_of_a_page_run(page: Path, tmp_path_factory):
    blocks, problems = blocks_of(page)
    assert not problems, "\n".join(problems)
    if not blocks:
        return  # a page that shows no command has nothing to run
    tmp_root = tmp_path_factory.getbasetemp() / "doc-commands"
    tmp_root.mkdir(exist_ok=True)
    env = environment(tmp_root)
    cwd = scratch_for(page, tmp_root)
    for b in blocks:
        if b.not_run:
            print(f"{b.where()}: not run: {b.not_run}")
            continue
        script = b.text
        for old, new in b.replacements:
            assert old in script, f"{b.where()}: `ci: replace` names {old!r}, which the block does not hold"
            script = script.replace(old, new)
        print(f"{b.where()}: running\n{script}")
        r = subprocess.run(["bash", "-euo", "pipefail", "-c", script], cwd=cwd, env=env,
                           capture_output=True, text=True, timeout=TIMEOUT_S)
        assert r.returncode == b.exit_status, (
            f"{b.where()}: exit {r.returncode}, expected {b.exit_status}\n--- script\n{script}"
            f"\n--- stdout\n{r.stdout[-4000:]}\n--- stderr\n{r.stderr[-4000:]}")
