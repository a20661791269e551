"""Every shell command and Python snippet in README.md and in the documentation's pages
(``docs/**/*.md``: the how-to pages, the results, the tutorials), as a user pastes it from the
repository's root.

* every command: the CLI accepts its arguments (``cosim``), the files it reads exist, the
  diagrams it names load with its ``--set`` overrides (what ``cosim check`` does), the scripts it
  runs exist, the extras it installs are declared;
* the commands and snippets that take seconds run, in order, in a scratch folder that holds the
  repository's ``diagrams/`` and ``examples/``;
* a block marked in the README (an HTML comment on the line before it, invisible when rendered)
  is a ``synopsis`` (optional ``[...]`` and ``a|b``: its options must exist), ``slow`` (minutes:
  parsed and checked, not run; other tests run a short version), ``needs TOOL`` (a tool we do not
  install), ``fragment`` (a piece of a larger snippet: compiled only), or gives a ``prelude`` the
  snippet runs after.

The tutorials (``docs/tutorials/``) are notebooks that the site's build executes
(``tests/test_docs.py``): their ``%%bash`` cells run there, and fail the build on a non-zero exit;
here each of their commands is checked (the CLI accepts it, the diagrams it names exist), not run
a second time. Their plain ```` ```bash ```` blocks are what the build does not run: each
carries a marker (``needs OMSimulator``, ``slow``).
"""

from __future__ import annotations

import contextlib
import re
import shlex
import tomllib
from dataclasses import dataclass
from pathlib import Path

import matplotlib
import pytest

from cosim.cli import _parser, main

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = ROOT / "docs"
#: docs/ folders of data, not pages (the site's conf.py excludes them too)
NOT_PAGES = ("_build", "controller_study", "linearize_plant_t0", "linearize_closed_loop_t8")
PAGES = [README, *sorted(p for p in DOCS.rglob("*.md") if p.relative_to(DOCS).parts[0] not in NOT_PAGES)]
MARKER = re.compile(r"<!--\s*readme-test:\s*(.*?)\s*-->")
NOTEBOOK = "notebook"  # the marker of a tutorial's %%bash cell: the site's build runs it


@dataclass
class Snippet:
    page: str  # relative to the repository's root
    line: int  # of the opening fence
    language: str
    text: str
    marker: str

    @property
    def id(self) -> str:
        return f"{self.page}:{self.line}"


def _code_cell(page: str, line: int, body: list[str]) -> Snippet | None:
    """A notebook's ``{code-cell}``: its ``%%bash`` cells as shell snippets; Python cells are the
    build's to run."""
    while body and (body[0].startswith(":") or not body[0].strip()):  # the cell's options
        body = body[1:]
    if body and body[0].strip() == "%%bash":
        return Snippet(page, line, "bash", "\n".join(body[1:]), NOTEBOOK)
    return None


def snippets(path: Path = README) -> list[Snippet]:
    page = path.relative_to(ROOT).as_posix()
    lines = path.read_text().splitlines()
    found, i = [], 0
    while i < len(lines):
        if lines[i].startswith("```"):
            language, start = lines[i][3:].strip(), i
            j = i + 1
            while not lines[j].startswith("```"):
                j += 1
            body = lines[start + 1:j]
            if language.startswith("{code-cell}"):
                cell = _code_cell(page, start + 1, body)
                found += [cell] if cell else []
            else:
                marker = MARKER.search(lines[start - 1]) if start else None
                found.append(Snippet(page, start + 1, language, "\n".join(body), marker.group(1) if marker else ""))
            i = j
        i += 1
    return found


def _is_shell(s: Snippet) -> bool:
    first = s.text.lstrip().split(maxsplit=1)[0] if s.text.strip() else ""
    return s.language == "bash" or (s.language == "" and first in ("cosim", "python"))


ALL = [s for page in PAGES for s in snippets(page)]
SHELL = [s for s in ALL if _is_shell(s)]
PYTHON = [s for s in ALL if s.language == "python"]


def commands(s: Snippet) -> list[list[str]]:
    """The snippet's commands: continuation lines joined, comments dropped, ``&&`` split."""
    text = s.text.replace("\\\n", " ")
    out = []
    for line in text.splitlines():
        words = shlex.split(line, comments=True)
        while words:
            cut = words.index("&&") if "&&" in words else len(words)
            out.append(words[:cut])
            words = words[cut + 1:]
    return out


def _synopsis(words: list[str]) -> list[str]:
    """A synopsis line as one command: optional groups kept, ``a|b`` as ``a``, ``--set ...`` dropped."""
    out = []
    for word in words:
        word = word.strip("[]")
        if word == "...":
            if out and out[-1] == "--set":
                out.pop()
            continue
        out.append(word.split("|")[0])
    return out


def _check_command(words: list[str], marker: str, written: set[str]) -> None:
    if marker.startswith("synopsis"):
        words = _synopsis(words)
    program, *args = words
    if marker.startswith("needs") and program.lower() in marker.lower().split():
        return  # the tool we do not install (its name in the marker)
    if program == "python" and args[:2] == ["-m", "pip"]:
        declared = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"])
        for target in args[3:]:
            extras = re.findall(r"\[([^]]+)\]", target)
            assert all(e in declared for group in extras for e in group.split(",")), f"undeclared extra in {target}"
        return
    if program == "python" and args[:2] in (["-m", "pytest"], ["-m", "sphinx"]):
        return  # the tests, the site's build: this session runs them (tests/test_docs.py builds the site)
    if program == "python":
        assert (ROOT / args[0]).is_file(), f"no script {args[0]}"
        return
    assert program == "cosim", f"unexpected program {program}"
    try:
        parsed = _parser().parse_args(args)
    except SystemExit as stop:
        raise AssertionError(f"cosim does not accept: {shlex.join(args)}") from stop
    diagram = str(getattr(parsed, "diagram", None) or "")
    output = getattr(parsed, "output", None) or getattr(parsed, "out", None)
    if output:
        written.add(str(output))
    if marker == NOTEBOOK:  # the build runs the cell, after the cells that write what it reads
        assert not diagram.startswith("diagrams/") or (ROOT / diagram).is_file(), f"no diagram {diagram}"
        return
    if diagram.endswith((".yaml", ".yml")):
        assert (ROOT / diagram).is_file(), f"no diagram {diagram}"
        if any(w in (ROOT / diagram).read_text() for w in written):
            return  # it reads what an earlier command of the snippet writes
        sets = [w for value in getattr(parsed, "overrides", []) for w in ("--set", value)]
        with contextlib.chdir(ROOT):
            assert main(["check", diagram, *sets]) == 0, f"cosim check {diagram} {sets}"


@pytest.mark.parametrize("snippet", SHELL, ids=[s.id for s in SHELL])
def test_every_command_is_one_the_cli_accepts_on_files_that_exist(snippet):
    written: set[str] = set()
    for words in commands(snippet):
        _check_command(words, snippet.marker, written)


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    """A folder laid out like the repository's root for what the README reads, where it writes."""
    folder = tmp_path_factory.mktemp("readme")
    for name in ("diagrams", "examples"):
        (folder / name).symlink_to(ROOT / name)
    matplotlib.use("Agg")
    return folder


def _runs(s: Snippet) -> bool:
    return not s.marker.startswith(("synopsis", "slow", "needs", "fragment", NOTEBOOK))


QUICK = [page.relative_to(ROOT).as_posix() for page in PAGES
         if any(_runs(s) and s.page == page.relative_to(ROOT).as_posix() for s in SHELL)]
_RAN: set[str] = set()  # commands two pages show alike (the quick start) run once per process


@pytest.mark.parametrize("page", QUICK)
def test_each_pages_quick_commands_run_in_order(scratch, capsys, page):
    """The quick start's run, the drawing, the snapshot run, the SSP export and import (each
    through the CLI's entry point, as the shell would call it, from the scratch folder)."""
    ran = []
    with contextlib.chdir(scratch):
        for snippet in (s for s in SHELL if _runs(s) and s.page == page):
            for words in commands(snippet):
                if words[0] == "python":  # pip, pytest, sphinx: this session is what they set up
                    continue
                if shlex.join(words) not in _RAN:
                    assert main(words[1:]) == 0, f"{snippet.id}: {shlex.join(words)}"
                    _RAN.add(shlex.join(words))
                ran.append(shlex.join(words))
    assert ran, "no command ran"
    if page == "README.md":
        assert (scratch / "results" / "gierlak2019" / "results.csv").is_file()


def test_the_readme_and_the_docs_have_commands_and_snippets():
    assert "README.md" in QUICK and len(QUICK) >= 4
    assert {s.page for s in SHELL if s.marker == NOTEBOOK} >= {
        f"docs/tutorials/{name}.md" for name in ("paper_scenario", "fmu_plant", "export_fmu_ssp", "linearize",
                                                  "dask_sweep")}
    assert len(PYTHON) >= 6


@pytest.mark.parametrize("snippet", PYTHON, ids=[s.id for s in PYTHON])
def test_every_python_snippet_runs(scratch, snippet, monkeypatch):
    code = compile(snippet.text, snippet.id, "exec")
    if not _runs(snippet) and not snippet.marker.startswith("prelude"):
        return  # compiled: a fragment, or a slow one
    prelude = snippet.marker[len("prelude"):].strip() if snippet.marker.startswith("prelude") else ""
    monkeypatch.chdir(scratch)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    if "results/gierlak2019\"" in snippet.text and not (scratch / "results" / "gierlak2019").is_dir():
        assert main(["run", "diagrams/gierlak2019.yaml", "--out", "results/gierlak2019", "--overwrite"]) == 0
    namespace: dict = {"__name__": "__readme__"}
    exec(compile(f"import cosim\n{prelude}", f"{snippet.id} prelude", "exec"), namespace)  # noqa: S102
    exec(code, namespace)  # noqa: S102 - the README's own snippet


def _cosim_commands() -> list[tuple[str, list[str]]]:
    out = []
    for snippet in (s for s in SHELL if s.marker != NOTEBOOK):  # the tutorials' mistakes: their how-to pages'
        for words in commands(snippet):
            if snippet.marker.startswith("synopsis"):
                words = _synopsis(words)
            if words[0] == "cosim" and "--scheduler" not in words:
                out.append((snippet.id, words[1:]))
    return out


def _mistakes(args: list[str]) -> list[tuple[str, list[str]]]:
    """What a user gets wrong in a command: the file, a --set key or value, a setting, a name."""
    out = []
    path = next((a for a in args[1:] if a.endswith((".yaml", ".ssp")) and not a.startswith("-")), None)
    if path:
        out.append(("a misspelt file", [a.replace(path, path.replace("gierlak2019", "gierlak2O19")) if a == path
                                        else a for a in args]))
    if args[0] in ("run", "check", "draw", "export-fmu", "export-ssp", "linearize", "sweep") and path and \
            path.endswith(".yaml"):
        out += [("an unknown parameter", [*args, "--set", "arm.l3=0.2"]),
                ("a value of the wrong type", [*args, "--set", "arm.l1=long"]),
                ("a setting out of range", [*args, "--set", "simulation.step=0"]),
                ("a --set without =", [*args, "--set", "arm.l1"])]
    for flag, wrong in (("--blocks", "arm,srface"), ("--inputs", "controller.v"), ("--at", "t=eight"),
                        ("--solver-step", "fast"), ("--interface", "mx")):
        if flag in args:
            k = args.index(flag)
            out.append((f"a wrong {flag}", [*args[:k + 1], wrong, *args[k + 2:]]))
    return out


MISTAKES = list({shlex.join(args): (f"{where} {what}: cosim {shlex.join(args)}", args)  # a command two pages show: once
                 for where, command in _cosim_commands() for what, args in _mistakes(command)}.values())


@pytest.mark.parametrize("args", [a for _, a in MISTAKES], ids=[m for m, _ in MISTAKES])
def test_a_mistake_in_a_readme_command_is_exit_2_and_a_short_message_never_an_internal_error(
        scratch, args, capsys, monkeypatch):
    monkeypatch.chdir(scratch)
    try:
        code = main(args)
    except SystemExit as stop:  # argparse: a flag's value it cannot take
        code = stop.code
    err = capsys.readouterr().err
    assert code == 2, err
    assert "internal error" not in err and "Traceback" not in err
    assert 0 < len(err.strip().splitlines()) <= 3, err
