"""The examples run: every notebook top to bottom, every script, and every command the docs give."""

from __future__ import annotations

import re
import shlex
import shutil
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import nbclient
import nbformat
import pytest

from situated.cli import main
from situated.rules import check_program, load_program

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
NOTEBOOKS = sorted(EXAMPLES.glob("*.ipynb"))
SCRIPTS = sorted(EXAMPLES.glob("*.py"))
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md")), *sorted(EXAMPLES.glob("*.md"))]

#: A file argument is one whose name ends in one of these.
FILE_SUFFIXES = (".yaml", ".yml", ".pl", ".py", ".csv", ".parquet", ".ipynb")
#: Options whose value is a file the command writes, which need not exist beforehand.
OUTPUT_OPTIONS = frozenset({"--plot", "--trace", "--output", "-o", "--out", "--animate", "--table"})
#: Programs whose file arguments are checked.
PROGRAMS = frozenset({"situated", "python", "python3", "jupyter"})
#: Fenced blocks in these languages hold commands (an unlabelled fence too).
SHELL_FENCES = frozenset({"", "bash", "sh", "shell", "console", "text"})
#: Shell operators that end one command and start the next.
OPERATORS = frozenset({"&&", "||", "|", ";", "&"})
#: A placeholder such as SPEC.yaml or PATH.csv: its name before the suffix is in capitals.
PLACEHOLDER = re.compile(r"[A-Z][A-Z0-9_]*\Z")
FENCE = re.compile(r"\s*(```|~~~)\s*([\w+-]*)")
INLINE_CODE = re.compile(r"`([^`\n]+)`")
# A kernel starts slowly on a loaded machine; these bound a hang, they are not speed targets.
CELL_TIMEOUT = 600
STARTUP_TIMEOUT = 300


@dataclass(frozen=True)
class Command:
    """One command line shown in a Markdown file."""

    doc: Path
    line: int
    text: str
    argv: tuple[str, ...]

    def where(self) -> str:
        """``file:line`` of the command, the file relative to the repository."""
        return f"{self.doc.relative_to(ROOT) if self.doc.is_relative_to(ROOT) else self.doc}:{self.line}"


def _split(text: str) -> list[list[str]]:
    """The commands in one shell line, split at operators; a comment ends the line."""
    lexer = shlex.shlex(text, posix=True, punctuation_chars=True)
    lexer.whitespace_split = True
    try:
        tokens = list(lexer)
    except ValueError:  # an unbalanced quote in prose; plain words are still worth checking
        tokens = text.split()
    commands: list[list[str]] = [[]]
    for token in tokens:
        if token in OPERATORS:
            commands.append([])
        else:
            commands[-1].append(token)
    return [c for c in commands if c]


def _program(argv: list[str]) -> list[str]:
    """``argv`` from its program on, past any leading ``NAME=value`` settings; empty if none is ours."""
    while argv and re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*=.*", argv[0]):
        argv = argv[1:]
    return argv if argv and argv[0] in PROGRAMS else []


def commands_in(doc: Path, text: str | None = None) -> Iterator[Command]:
    """Every command of :data:`PROGRAMS` in ``doc``: in shell code blocks, and in inline code."""
    lines = (doc.read_text("utf-8") if text is None else text).splitlines()
    fence: str | None = None  # the open fence's language, None outside a block
    pending = ""  # a line continued with a backslash
    for number, line in enumerate(lines, start=1):
        opened = FENCE.match(line)
        if opened:
            fence = opened.group(2).lower() if fence is None else None
            pending = ""
            continue
        if fence is None:
            candidates = [m.group(1) for m in INLINE_CODE.finditer(line)]
        elif fence in SHELL_FENCES:
            body = pending + line.strip()
            if body.endswith("\\"):
                pending = body[:-1] + " "
                continue
            pending = ""
            candidates = [body.removeprefix("$ ")]
        else:
            continue
        for candidate in candidates:
            for argv in _split(candidate):
                ours = _program(argv)
                if ours:
                    yield Command(doc, number, candidate, tuple(ours))


def file_arguments(argv: tuple[str, ...]) -> Iterator[str]:
    """The arguments of ``argv`` that name input files: outputs and placeholders left out."""
    skip_next = False
    for raw in argv[1:]:
        if skip_next:
            skip_next = False
            continue
        option, _, value = raw.partition("=")
        if option in OUTPUT_OPTIONS:
            skip_next = not value
            continue
        for part in (value if raw.startswith("-") and value else raw).split("|"):
            name = part.strip("[](){},;'\"")
            if not name.endswith(FILE_SUFFIXES) or "..." in name:
                continue
            if PLACEHOLDER.match(Path(name).name.split(".")[0]):
                continue
            yield name


def missing_files(commands: Iterator[Command]) -> list[str]:
    """One line per file a command names that does not exist relative to the repository's root."""
    return [
        f"{c.where()}: `{c.text}` names {name}, which does not exist"
        for c in commands
        for name in file_arguments(c.argv)
        if not (ROOT / name).exists()
    ]


# -- the checker itself ---------------------------------------------------------------------------------


def test_the_checker_reports_a_missing_file_with_its_line():
    """A command naming a file that is not there is reported with the doc's name and line."""
    doc = ROOT / "docs" / "made-up.md"
    text = "# Title\n\n```bash\nsituated run --middle-rules not_here.pl  # a comment\n```\n"
    [problem] = missing_files(commands_in(doc, text))
    assert problem == (
        "docs/made-up.md:4: `situated run --middle-rules not_here.pl  # a comment` names not_here.pl,"
        " which does not exist"
    )


@pytest.mark.parametrize(
    "text",
    [
        "```console\n$ situated sweep examples/sweep.yaml -o out.parquet --plot=out.png\n```\n",
        "```text\nsituated run [WORLD] [--plot PATH.png | --no-plot] [--trace PATH.csv|PATH.parquet]\n```\n",
        "Run `situated sweep SPEC.yaml`, or `situated run examples/world.yaml --trace t.csv`.\n",
        "```python\nsituated = load('gone.yaml')\n```\n",
        "```bash\npip install . && python benchmarks/bench_delivery.py --runs 1\n```\n",
    ],
)
def test_the_checker_accepts_outputs_placeholders_and_existing_files(text):
    """Outputs, capitalised placeholders, files that exist and non-shell code are not reported."""
    assert missing_files(commands_in(ROOT / "x.md", text)) == []


@pytest.mark.parametrize(
    ("text", "missing"),
    [
        ("Then `situated rules check my.pl`.\n", "my.pl"),
        ("```sh\nSITUATED_DEBUG=1 situated run gone.yaml\n```\n", "gone.yaml"),
        ("```bash\ncd x && situated serve world.yaml --port 0\n```\n", "world.yaml"),
        ("```bash\nsituated rules simulate \\\n    whole.pl --to 3\n```\n", "whole.pl"),
        ("```\n$ python examples/nothing.py\n```\n", "examples/nothing.py"),
        ("```bash\nsituated run --middle-rules=mine.pl\n```\n", "mine.pl"),
    ],
)
def test_the_checker_finds_missing_files_in_every_form_of_command(text, missing):
    """Inline code, settings before the program, operators, continued lines and --opt=value are all read."""
    [problem] = missing_files(commands_in(ROOT / "x.md", text))
    assert f"names {missing}," in problem


# -- the docs -------------------------------------------------------------------------------------------


@pytest.mark.parametrize("doc", DOCS, ids=[str(d.relative_to(ROOT)) for d in DOCS])
def test_every_command_in_the_docs_names_files_that_exist(doc):
    """Each file a documented command reads (a world, a rule program, a script, a notebook) ships."""
    problems = missing_files(commands_in(doc))
    assert not problems, "\n".join(problems)


def test_the_readme_and_the_examples_list_every_example():
    """examples/README.md names every notebook, script and file in examples/."""
    listed = (EXAMPLES / "README.md").read_text("utf-8")
    shipped = [p.name for p in EXAMPLES.iterdir() if p.is_file() and p.name != "README.md"]
    assert shipped
    assert [name for name in shipped if f"`{name}`" not in listed] == []


# -- notebooks ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("notebook", NOTEBOOKS, ids=[n.name for n in NOTEBOOKS])
def test_notebook_is_stored_without_outputs(notebook):
    """Notebooks are committed with their outputs cleared, so that their diffs stay small."""
    nb = nbformat.read(notebook, as_version=4)
    nbformat.validate(nb)
    code = [cell for cell in nb.cells if cell.cell_type == "code"]
    assert code
    assert [c.id for c in code if c.outputs or c.execution_count is not None] == []


@pytest.mark.parametrize("notebook", NOTEBOOKS, ids=[n.name for n in NOTEBOOKS])
def test_notebook_runs_top_to_bottom(notebook):
    """Every cell runs without an error in a fresh python3 kernel, in the notebook's own folder."""
    nb = nbformat.read(notebook, as_version=4)
    client = nbclient.NotebookClient(
        nb,
        kernel_name="python3",
        timeout=CELL_TIMEOUT,
        startup_timeout=STARTUP_TIMEOUT,
        resources={"metadata": {"path": str(EXAMPLES)}},
    )
    client.execute()  # raises CellExecutionError, naming the cell, on the first error
    outputs = [o for cell in nb.cells if cell.cell_type == "code" for o in cell.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    assert any("image/png" in o.get("data", {}) for o in outputs), "a notebook shows at least one plot"


def test_the_notebooks_cover_every_part_of_the_lecture():
    """There is a notebook for each of the five parts of the lecture the examples teach."""
    parts = {
        "01_body_and_controller.ipynb",
        "02_hierarchy_and_rates.ipynb",
        "03_delivery_robot_changing_world.ipynb",
        "04_axiomatized_layers.ipynb",
        "05_agent_state.ipynb",
    }
    assert parts <= {n.name for n in NOTEBOOKS}


# -- scripts and commands -------------------------------------------------------------------------------


@pytest.mark.parametrize("script", SCRIPTS, ids=[s.name for s in SCRIPTS])
def test_example_script_runs(script, tmp_path):
    """Each example script runs as a user runs it, in a fresh interpreter, and exits cleanly."""
    done = subprocess.run(  # noqa: S603 - our own interpreter on our own example
        [sys.executable, str(script)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
        stdin=subprocess.DEVNULL,
    )
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""
    assert done.stdout


def test_shuttle_is_the_readme_layer_and_prints_what_its_docstring_says(tmp_path):
    """examples/shuttle.py is the README's Shuttle example, and prints the line its docstring quotes."""
    readme = (ROOT / "README.md").read_text("utf-8")
    [block] = [b for b in re.findall(r"```python\n(.*?)```", readme, re.DOTALL) if "class Shuttle" in b]
    source = (EXAMPLES / "shuttle.py").read_text("utf-8")
    assert block in source
    done = subprocess.run(  # noqa: S603 - our own interpreter on our own example
        [sys.executable, str(EXAMPLES / "shuttle.py")],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
        check=True,
        stdin=subprocess.DEVNULL,
    )
    line = done.stdout.strip()
    assert line.startswith("<Shuttle<middle<body>>> ")
    assert f"    {line}\n" in source


#: The example rule programs, as they are read together.
RULE_PROGRAMS = (("my_middle.pl", "missing.pl"), ("my_top.pl",), ("whole.pl",))


def test_every_example_rule_program_is_in_a_program_that_checks():
    """Each .pl file in examples/ belongs to one of the programs the next test checks."""
    grouped = sorted(f for group in RULE_PROGRAMS for f in group)
    assert sorted(p.name for p in EXAMPLES.glob("*.pl")) == grouped


@pytest.mark.parametrize("files", RULE_PROGRAMS, ids=" + ".join)
def test_example_rule_program_checks_clean(files):
    """Each example rule program loads with no errors and no warnings: an example teaches no bad habits."""
    assert check_program(load_program([EXAMPLES / f for f in files])) == []


def example_commands() -> list[Command]:
    """The ``situated`` commands examples/README.md gives, but the sweep's (tests/sweep runs it)."""
    return [
        c
        for c in commands_in(EXAMPLES / "README.md")
        if c.argv[0] == "situated" and len(c.argv) > 1 and c.argv[1] != "sweep"
    ]


def test_the_examples_readme_gives_a_command_for_each_rule_program_and_world():
    """Each shipped world and rule program has a command that uses it, which the next test runs."""
    named = {Path(name).name for c in example_commands() for name in file_arguments(c.argv)}
    files = {p.name for p in EXAMPLES.iterdir() if p.suffix in {".pl", ".yaml"} and p.name != "sweep.yaml"}
    assert files
    assert files <= named


@pytest.mark.parametrize("command", example_commands(), ids=lambda c: c.text)
def test_example_command_runs_cleanly(command, tmp_path, monkeypatch, capsys):
    """Each command examples/README.md gives succeeds; rule programs check clean, and plans finish."""
    shutil.copytree(EXAMPLES, tmp_path / "examples")
    monkeypatch.chdir(tmp_path)
    status = main(list(command.argv[1:]))
    out, err = capsys.readouterr()
    assert status == 0, err
    if command.argv[1:3] == ("rules", "check"):
        assert out == ""
        assert err.endswith(" 0 error(s), 0 warning(s)\n")
    elif command.argv[1] == "run":
        assert "plan finished" in out
    elif command.argv[1:3] == ("rules", "simulate"):
        ticks = int(command.argv[command.argv.index("--to") + 1])
        assert len(out.splitlines()) == ticks + 1
