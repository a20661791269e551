"""Every shell command and Python snippet in README.md, as a user pastes it from the repository's
root.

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
MARKER = re.compile(r"<!--\s*readme-test:\s*(.*?)\s*-->")


@dataclass
class Snippet:
    line: int  # of the opening fence
    language: str
    text: str
    marker: str

    @property
    def id(self) -> str:
        return f"README.md:{self.line}"


def snippets() -> list[Snippet]:
    lines = README.read_text().splitlines()
    found, i = [], 0
    while i < len(lines):
        if lines[i].startswith("```"):
            language, start = lines[i][3:].strip(), i
            j = i + 1
            while not lines[j].startswith("```"):
                j += 1
            marker = MARKER.search(lines[start - 1]) if start else None
            found.append(Snippet(start + 1, language, "\n".join(lines[start + 1:j]), marker.group(1) if marker else ""))
            i = j
        i += 1
    return found


def _is_shell(s: Snippet) -> bool:
    first = s.text.lstrip().split(maxsplit=1)[0] if s.text.strip() else ""
    return s.language == "bash" or (s.language == "" and first in ("cosim", "python"))


SHELL = [s for s in snippets() if _is_shell(s)]
PYTHON = [s for s in snippets() if s.language == "python"]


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
    if program == "python" and args[:2] == ["-m", "pip"]:
        declared = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"])
        for target in args[3:]:
            extras = re.findall(r"\[([^]]+)\]", target)
            assert all(e in declared for group in extras for e in group.split(",")), f"undeclared extra in {target}"
        return
    if program == "python" and args[:2] == ["-m", "pytest"]:
        return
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
    return not s.marker.startswith(("synopsis", "slow", "needs", "fragment"))


def test_the_readmes_quick_commands_run_in_order(scratch, capsys):
    """The quick start's run, the drawing, the snapshot run, the SSP export and import (each
    through the CLI's entry point, as the shell would call it, from the scratch folder)."""
    ran = []
    with contextlib.chdir(scratch):
        for snippet in (s for s in SHELL if _runs(s)):
            for words in commands(snippet):
                if words[0] == "python":  # pip and pytest: this session is what they set up
                    continue
                assert main(words[1:]) == 0, f"{snippet.id}: {shlex.join(words)}"
                ran.append(shlex.join(words))
    assert ran, "no command ran"
    assert (scratch / "results" / "gierlak2019" / "results.csv").is_file()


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
    for snippet in SHELL:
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


MISTAKES = [(f"{where} {what}: cosim {shlex.join(args)}", args) for where, command in _cosim_commands()
            for what, args in _mistakes(command)]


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
