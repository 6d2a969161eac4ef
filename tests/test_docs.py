"""The guide still says what the code does: commands, paths and names in README.md and docs/.

Every ``python -m fsi_dlm ...`` command line of ``README.md`` and ``docs/*.md``
(in code blocks and in inline code) must be accepted by the command line's own
parser, and, when it names no placeholder, its values must pass the same
checks a run makes before it builds anything (``Parameters.validate``). Nothing
is run: this is parse-only and takes a few seconds.

A synopsis is written so that it expands into commands: ``[...]`` is optional
(checked with it), ``{a,b,c}`` one of the alternatives (each is checked),
``...`` "and so on" (dropped), ``--help`` is dropped (the rest is checked), and
the placeholders of ``PLACEHOLDERS`` stand
for a value (a command with one is parsed, not validated).

Also checked: every repository path the pages mention (``fsi_dlm/...``,
``forms/...``, ``tests/...``, ``benchmarks/...``, ``demos/...``, ``docs/...``)
exists, every dotted name ``fsi_dlm.x.y`` imports, and every ``make TARGET``
is a target of the Makefile.
"""

import argparse
import importlib
import itertools
import re
import shlex
from pathlib import Path

import pytest

from fsi_dlm import problems
from fsi_dlm.cli.commands import build_parser
from fsi_dlm.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]

#: placeholder -> a value that parses in its place (such a command is not validated)
PLACEHOLDERS = {
    "DIR": "results/placeholder",
    "RUN_DIR": "results/placeholder",
    "REFERENCE_DIR": "results/placeholder_ref",
    "NAME_OR_FILE": "channel-bar",
    "FILE.msh": "solid.msh",
    "FILE": "config.toml",
    "OPTIONS": None,  # the problem's options: nothing in their place
    "H": "0.05",
    "N": "2",
    "T": "1",
    "W": "0.2",
}

#: the studies with parts, and the module whose PARTS lists them
STUDY_PARTS = {
    "particle": "fsi_dlm.studies.particle_cases",
    "suspension": "fsi_dlm.studies.suspension_cases",
    "viscoelastic": "fsi_dlm.studies.viscoelastic",
}

FENCE = re.compile(r"^( *)(```+|~~~+)[^\n]*\n(.*?)^\1\2[ \t]*$", re.S | re.M)
INLINE = re.compile(r"(?<!`)`([^`]+)`(?!`)")
COMMAND = re.compile(r"(?:^|[\s(])(?:\S*/)?(?:python3?\s+-m\s+fsi_dlm|fsi-dlm)\s+(.*)$")


def _snippets(text: str) -> list[str]:
    """The code of a page: each line of its code blocks, and each inline code span."""
    out = []
    for block in FENCE.finditer(text):
        out += block.group(3).replace("\\\n", " ").splitlines()
    prose = FENCE.sub("", text)
    out += [m.group(1).replace("\n", " ") for m in INLINE.finditer(prose)]
    return out


def _commands() -> list[tuple[str, str]]:
    """(page, command line after ``fsi_dlm``) for every command of the pages.

    ``python -m fsi_dlm <command>`` (a word in angle brackets first) names the
    command line itself, not a command, and is left out.
    """
    found = []
    for page in PAGES:
        for snippet in _snippets(page.read_text()):
            m = COMMAND.search(snippet.split(" # ")[0].split("  #")[0])
            if m and m.group(1).strip() and not m.group(1).startswith("<"):
                found.append((page.relative_to(ROOT).as_posix(), m.group(1).strip()))
    return found


def _expand(line: str) -> list[list[str]]:
    """The argument lists a synopsis stands for (see the module docstring)."""
    words = shlex.split(line.replace("[", " ").replace("]", " "))
    choices = []
    for w in words:
        if w == "...":
            continue
        m = re.fullmatch(r"\{([^{}\s]+)\}", w)
        choices.append(m.group(1).split(",") if m and "," in w else [w])
    return [list(c) for c in itertools.product(*choices)]


def _substitute(argv: list[str]) -> tuple[list[str], bool]:
    """The placeholders replaced by values; True when there was none."""
    out, plain = [], True
    for w in argv:
        head = w.split("/", 1)[0]
        if w in PLACEHOLDERS or head in PLACEHOLDERS:
            plain = False
            key = w if w in PLACEHOLDERS else head
            value = PLACEHOLDERS[key]
            if value is not None:
                out.append(value + w[len(key) :])
        else:
            out.append(w)
    return out, plain


class _Refusing(argparse.ArgumentParser):
    def error(self, message: str):
        raise ConfigError(f"{self.prog}: {message}")


def _check(argv: list[str], validate: bool) -> None:
    """Parse ``argv`` as the command line does; validate its values if asked."""
    args = build_parser(argv).parse_args(argv)
    if args.command == "run" and validate and not hasattr(args, "config"):
        from fsi_dlm.simulation.command import resolve_parameters

        if not hasattr(args, "resume"):
            resolve_parameters(args)
    elif args.command == "reference" and args.problem is not None:
        if not args.problem:
            raise ConfigError("reference --problem: needs a problem name or a .py file")
        from fsi_dlm.problems.parameters import Parameters
        from fsi_dlm.reference.generic import add_problem_options

        module = problems.load(args.problem[0])
        parser = _Refusing(prog=f"reference --problem {args.problem[0]}", allow_abbrev=False)
        add_problem_options(parser, module)
        ns = parser.parse_args(args.problem[1:])
        if validate:
            values = {q.name: getattr(ns, q.name) for q in module.PARAMETERS if hasattr(ns, q.name)}
            Parameters(problem=args.problem[0], **values).validate("command line")
    elif args.command == "study" and validate and hasattr(args, "parts"):
        from fsi_dlm.studies.runner import parse_parts

        known = importlib.import_module(STUDY_PARTS[args.name]).PARTS
        parse_parts(args.parts, known)


COMMANDS = _commands()


def test_the_pages_have_commands():
    pages = {page for page, _ in COMMANDS}
    assert "README.md" in pages
    assert len(COMMANDS) > 40, COMMANDS


@pytest.mark.parametrize(("page", "line"), COMMANDS, ids=[f"{p}:{c[:60]}" for p, c in COMMANDS])
def test_command_runs_as_written(page, line):
    for argv in _expand(line):
        argv, plain = _substitute([w for w in argv if w not in ("--help", "-h")])
        try:
            _check(argv, validate=plain)
        except ConfigError as e:
            pytest.fail(f"{page}: python -m fsi_dlm {shlex.join(argv)}\n  {e}")


PATH = re.compile(r"(?<![\w./-])((?:fsi_dlm|forms|tests|benchmarks|demos|docs)/[\w./*-]*[\w*/])")
DOTTED = re.compile(r"(?<![\w./-])(fsi_dlm(?:\.[A-Za-z_]\w*)+)")
MAKE = re.compile(r"(?<![\w-])make(?: [A-Z_]+=\S+)* ([a-z][\w-]*)")


def _mentions(pattern: re.Pattern, code_only: bool = False) -> list[tuple[str, str]]:
    """(page, match) for every match of ``pattern`` in the pages (or in their code only)."""
    found = set()
    for page in PAGES:
        text = page.read_text()
        for part in _snippets(text) if code_only else [text]:
            found |= {
                (page.relative_to(ROOT).as_posix(), m.group(1)) for m in pattern.finditer(part)
            }
    return sorted(found)


def _missing(page: str, path: str) -> bool:
    base = (ROOT / page).parent if page.startswith("docs/") and path.startswith("figures") else ROOT
    return not any(base.glob(path.rstrip("/"))) if "*" in path else not (base / path).exists()


def test_paths_exist():
    """Paths of the repository (not those ``make docs`` writes, docs/_build/)."""
    missing = [
        f"{page}: {path}"
        for page, path in _mentions(PATH)
        if not path.startswith("docs/_build") and _missing(page, path)
    ]
    assert not missing, "\n".join(missing)


def _resolves(name: str) -> bool:
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        try:
            for attr in parts[i:]:
                obj = getattr(obj, attr)
        except AttributeError:
            return False
        return True
    return False


def test_dotted_names_import():
    missing = [f"{page}: {name}" for page, name in _mentions(DOTTED) if not _resolves(name)]
    assert not missing, "\n".join(missing)


def test_make_targets_exist():
    makefile = (ROOT / "Makefile").read_text()
    targets = set(re.findall(r"^([a-z][\w-]*):", makefile, re.M))
    missing = [f"{page}: make {t}" for page, t in _mentions(MAKE, True) if t not in targets]
    assert not missing, "\n".join(missing)
