"""The documentation (README.md and docs/*.md) says what is true: its relative links and
anchors resolve, every ``carsim`` command it shows parses, its TOML examples load, and the
Python examples of the README and of docs/api.md run."""

from __future__ import annotations

import argparse
import contextlib
import io
import re
import shlex
import tomllib
import unicodedata
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from carsim import cli
from carsim.errors import CarsimError
from carsim.scenario import SCENARIOS
from carsim.scenario_file import scenario_from_toml
from carsim.sweep.command import configure_parser
from carsim.sweep.resolve import points as sweep_points
from carsim.sweep.spec import parse_sweep

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
#: Pages whose Python examples are run (the others' are only compiled: they take minutes).
RUN_EXAMPLES = [ROOT / "README.md", ROOT / "docs" / "api.md"]
#: The README's example is the "ten-line" one.
README_EXAMPLE_LINES = 10
#: Info strings of fenced blocks that hold shell commands ("" = no language given).
SHELL_LANGUAGES = {"bash", "sh", "shell", "console", ""}

_FENCE = re.compile(r"^(```+|~~~+)\s*([\w+-]*)")
_LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
_CODE_SPAN = re.compile(r"(`+)(?:.+?)\1")
_HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")


@dataclass(frozen=True)
class Block:
    """A fenced code block: where it starts (1-based line), its language, its text."""

    page: Path
    line: int
    language: str
    text: str


def _split(page: Path) -> tuple[list[tuple[int, str]], list[Block]]:
    """The page's prose lines (numbered, outside fenced blocks) and its fenced blocks."""
    prose: list[tuple[int, str]] = []
    blocks: list[Block] = []
    fence: str | None = None
    start, language, body = 0, "", []
    for n, line in enumerate(page.read_text(encoding="utf-8").splitlines(), 1):
        if fence is None:
            m = _FENCE.match(line.strip())
            if m:
                fence, start, language, body = m.group(1), n, m.group(2).lower(), []
            elif not line.startswith("    "):  # an indented block is code too
                prose.append((n, line))
        elif line.strip().startswith(fence):
            blocks.append(Block(page, start, language, "\n".join(body)))
            fence = None
        else:
            body.append(line)
    assert fence is None, f"{page.name}:{start}: a fenced block is never closed"
    return prose, blocks


def _github_slug(text: str) -> str:
    """The forge's anchor of a heading (GitHub's rule)."""
    text = re.sub(r"[^\w\- ]", "", text.lower(), flags=re.UNICODE)
    return text.replace(" ", "-")


def _mkdocs_slug(text: str) -> str:
    """mkdocs' anchor of a heading (Python-Markdown's ``toc`` slugify)."""
    text = unicodedata.normalize("NFKD", text).encode("ascii", "ignore").decode("ascii")
    text = re.sub(r"[^\w\s-]", "", text).strip().lower()
    return re.sub(r"[-\s]+", "-", text)


def _heading_text(raw: str) -> str:
    """A heading as text: code spans and links reduced to their text, emphasis removed."""
    raw = re.sub(r"`([^`]*)`", r"\1", raw)
    raw = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", raw)
    return raw.replace("**", "").replace("*", "")


def anchors(page: Path) -> set[str]:
    """Anchors that both the forge and mkdocs give a heading of ``page``."""
    prose, _ = _split(page)
    out: set[str] = set()
    for _, line in prose:
        m = _HEADING.match(line)
        if m:
            text = _heading_text(m.group(2))
            if _github_slug(text) == _mkdocs_slug(text):
                out.add(_mkdocs_slug(text))
    return out


def links(page: Path) -> Iterator[tuple[int, str]]:
    """(line, target) of every Markdown link and image in the prose of ``page``."""
    prose, _ = _split(page)
    for n, line in prose:
        for m in _LINK.finditer(_CODE_SPAN.sub("", line)):
            yield n, m.group(1)


def test_the_pages_are_found() -> None:
    names = {p.relative_to(ROOT).as_posix() for p in PAGES}
    assert {"README.md", "docs/index.md", "docs/api.md", "docs/sweeps.md"} <= names


def broken_links(page: Path, root: Path = ROOT) -> list[str]:
    """Every relative link of ``page`` whose file or heading anchor does not exist."""
    broken = []
    for n, target in links(page):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target):  # https:, mailto:: not checked here
            continue
        path_part, _, anchor = target.partition("#")
        dest = (page.parent / path_part).resolve() if path_part else page
        if not dest.exists():
            broken.append(f"{page.name}:{n}: {target} (no such file)")
        elif path_part and root not in dest.parents:
            broken.append(f"{page.name}:{n}: {target} (outside the repository)")
        elif anchor and (dest.suffix != ".md" or anchor not in anchors(dest)):
            broken.append(f"{page.name}:{n}: {target} (no heading with that anchor)")
    return broken


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_relative_link_and_anchor_resolves(page: Path) -> None:
    assert broken_links(page) == []


def test_links_and_anchors_are_found_where_they_are() -> None:
    assert {"quick-start", "python-api", "documentation"} <= anchors(ROOT / "README.md")
    assert {"results-store", "built-in-sweeps", "speed-axis"} <= anchors(
        ROOT / "docs" / "sweeps.md")
    assert ("docs/api.md" in dict(links(ROOT / "README.md")).values()
            and "images/parking_panels.png" in dict(links(ROOT / "docs" / "reports.md")).values())


def test_a_broken_link_or_anchor_is_reported(tmp_path: Path) -> None:
    (tmp_path / "other.md").write_text("# Other page\n\n## A `code` heading\n")
    page = tmp_path / "page.md"
    page.write_text("[ok](other.md#a-code-heading) [gone](missing.md) ![img](nope.png)\n"
                    "[bad anchor](other.md#nowhere) [self](#page) `[code](missing.md)`\n"
                    "# Page\n")
    found = broken_links(page, root=tmp_path)
    assert [f.split(": ", 1)[1].split(" ")[0] for f in found] == [
        "missing.md", "nope.png", "other.md#nowhere"]


def test_docs_pages_link_only_inside_docs() -> None:
    # mkdocs serves docs/ alone: a relative link out of it breaks on the site.
    docs = ROOT / "docs"
    outside = []
    for page in PAGES:
        if docs not in page.parents:
            continue
        for n, target in links(page):
            path_part = target.partition("#")[0]
            if path_part and not re.match(r"^[a-z][a-z0-9+.-]*:", target) \
                    and docs not in (page.parent / path_part).resolve().parents:
                outside.append(f"{page.name}:{n}: {target}")
    assert outside == []


def test_the_readme_is_a_front_door() -> None:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 300
    assert 'pip install -e ".[test]" && python -m pytest' in text  # .ci/run runs it
    assert "## Contents" in text


# ----------------------------------------------------------------------------- commands


def _scenario_script_parser() -> argparse.ArgumentParser:
    p = cli._Parser(prog="scenarios/NAME.py")
    cli._add_run_options(p)
    return p


def _sweep_module_parser() -> argparse.ArgumentParser:
    p = cli._Parser(prog="python -m carsim.sweep")
    configure_parser(p)
    return p


def _parse(parser: argparse.ArgumentParser, argv: list[str]) -> str | None:
    """None if ``parser`` accepts ``argv`` (``--help``/``--version`` included), else why not."""
    try:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            parser.parse_args(argv)
    except CarsimError as exc:
        return str(exc)
    except SystemExit as exc:
        return None if exc.code in (0, None) else f"exit {exc.code}"
    return None


def check_command(command: str) -> str | None:
    """Why a shell command that names carsim does not parse, or None (also if it names none)."""
    for part in command.split("&&"):
        words = shlex.split(part, comments=True)
        while words and re.match(r"^[A-Za-z_][A-Za-z0-9_]*=", words[0]):
            words.pop(0)  # VAR=value in front
        if words[:1] == ["carsim"]:
            why = _parse(cli.build_parser(), words[1:])
        elif words[:3] == ["python", "-m", "carsim.sweep"]:
            why = _parse(_sweep_module_parser(), words[3:])
        elif len(words) >= 2 and words[0] == "python" and words[1].startswith("scenarios/"):
            name = Path(words[1]).stem
            if name not in SCENARIOS or not (ROOT / words[1]).is_file():
                return f"{words[1]}: no such scenario script"
            why = _parse(_scenario_script_parser(), words[2:])
        else:
            continue
        if why is not None:
            return why
    return None


def _commands() -> list[tuple[str, str]]:
    out = []
    for page in PAGES:
        for block in _split(page)[1]:
            if block.language not in SHELL_LANGUAGES:
                continue
            for k, line in enumerate(block.text.splitlines(), 1):
                line = line.strip()
                line = line[2:] if line.startswith("$ ") else line
                if re.search(r"\bcarsim\b|scenarios/\w+\.py", line):
                    out.append((f"{page.relative_to(ROOT)}:{block.line + k}", line))
    return out


COMMANDS = _commands()


def test_the_docs_show_commands_of_every_kind() -> None:
    shown = " ".join(c for _, c in COMMANDS)
    for needle in ("carsim run", "carsim validate", "carsim sweep", "carsim list",
                   "python scenarios/", "python -m carsim.sweep"):
        assert needle in shown


@pytest.mark.parametrize(("where", "command"), COMMANDS, ids=[w for w, _ in COMMANDS])
def test_every_carsim_command_shown_parses(where: str, command: str) -> None:
    assert check_command(command) is None, f"{where}: {command}"


@pytest.mark.parametrize("command", [
    "carsim run circle --plant bicycle",
    "carsim run circle --fps",
    "carsim sweep sweeps/speed.toml --backend cluster",
    "carsim frobnicate",
    "python -m carsim.sweep sweeps/speed.toml --bogus",
    "python scenarios/parking.py --camera top",
    "python scenarios/nowhere.py",
    "pip install -e . && carsim run circle --no-such-option",
])
def test_a_command_the_parser_rejects_is_reported(command: str) -> None:
    assert check_command(command) is not None


# ----------------------------------------------------------------------------- examples


def _blocks(language: str, pages: list[Path] = PAGES) -> list[Block]:
    return [b for page in pages for b in _split(page)[1] if b.language == language]


@pytest.mark.parametrize("block", _blocks("toml"),
                         ids=lambda b: f"{b.page.relative_to(ROOT)}:{b.line}")
def test_every_toml_example_loads(block: Block) -> None:
    doc = tomllib.loads(block.text)
    if "axes" in doc or "start_poses" in doc:
        if block.page.name == "README.md":  # a whole sweep file; sweeps.md lists every form
            sweep_points(parse_sweep(doc))
    else:
        scenario_from_toml(block.text, f"{block.page.name}:{block.line}")


@pytest.mark.parametrize("block", _blocks("python"),
                         ids=lambda b: f"{b.page.relative_to(ROOT)}:{b.line}")
def test_every_python_example_compiles(block: Block) -> None:
    compile(block.text, f"{block.page.name}:{block.line}", "exec")


def test_the_readme_has_one_short_python_example() -> None:
    (block,) = _blocks("python", [ROOT / "README.md"])
    assert len(block.text.strip().splitlines()) <= README_EXAMPLE_LINES


@pytest.mark.parametrize("block", _blocks("python", RUN_EXAMPLES),
                         ids=lambda b: f"{b.page.relative_to(ROOT)}:{b.line}")
def test_the_python_examples_run(block: Block, tmp_path: Path,
                                 monkeypatch: pytest.MonkeyPatch,
                                 capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)  # an example may write files
    exec(compile(block.text, f"{block.page.name}:{block.line}", "exec"), {})
    assert capsys.readouterr().out.strip()
