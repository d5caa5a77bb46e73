"""Duplicate-code scan of the product's source: copied runs and runs of the same shape.

    python -m tools.dupscan [--min-lines 5] [DIR ...]     # default: controller plant_sim sim dbc

pylint's ``symilar`` finds the runs; this module decides what "the same" means by what it hands it.  Each
Python (``tokenize``) and C file is rewritten line for line into its *shape*: every name becomes ``N``,
every number ``0``, every string ``S``; keywords, operators and the line structure stay.  Comments,
docstrings, import lines and pure declarations (``x: float = 0.0``, ``real_t x;``, enum members, list
items, struct initialisers) become blank lines, because a table of names is not logic, and symilar passes
over blank lines.  Two runs of ``--min-lines`` shaped lines that agree are a pair: a copy, or the same
logic under other names.

A pair that is there on purpose carries, at each of its places (inside the run, or on one of the
``MARKER_REACH`` lines above it), a comment ``deliberate duplicate: <the reason>``; the scan then leaves it
out of its verdict.  ``tests/test_duplicates.py`` fails on every other pair.
"""

from __future__ import annotations

import argparse
import io
import keyword
import re
import subprocess
import sys
import tempfile
import tokenize
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: The folders of the product whose source the issue 13 scan covers (tests, benches and tools excluded).
PACKAGES = ("controller", "plant_sim", "sim", "dbc")
SUFFIXES = (".py", ".c", ".h")
MIN_LINES = 5  # shaped lines, i.e. five lines of logic after declarations and comments are passed over
MARKER = re.compile(r"(#|/\*|//)\s*deliberate duplicate:\s*\S", re.IGNORECASE)
MARKER_REACH = 3  # lines above a run in which its marker may stand

# A shaped Python line that only declares: a name (with an annotation) bound to a literal, a name, a display
# of those or (at module level or annotated) a call of a name on them; an item of a list or dict display.
_ATOM = r"(-?0|S|N(\.N)*)"
_ITEMS = rf"({_ATOM}(, {_ATOM})*)?"
_ITEM = rf"{_ATOM},|{_ATOM}: {_ATOM},|N = {_ATOM},"
_PY_DECL = re.compile(
    rf"^(N(\.N)*(: [N\[\], |.]+)?( = ({_ATOM}|N(\.N)*\({_ITEMS}\)|[\[(]{_ITEMS},?[\])]( \* 0)?))?|{_ITEM})$")
_PY_LOCAL_DECL = re.compile(rf"^(N(\.N)*( = ({_ATOM}|[\[(]{_ITEMS},?[\])]( \* 0)?))?|{_ITEM})$")
_C_TOKEN = re.compile(r'"(?:\\.|[^"\\])*"|\'(?:\\.|[^\'\\])*\'|[A-Za-z_]\w*|\d[\w.]*|\S')
_C_KEYWORDS = frozenset((
    "auto", "break", "case", "char", "const", "continue", "default", "do", "double", "else", "enum",
    "extern", "float", "for", "goto", "if", "inline", "int", "long", "register", "restrict", "return",
    "short", "signed", "sizeof", "static", "struct", "switch", "typedef", "union", "unsigned", "void",
    "volatile", "while"))
# A shaped C line that only declares: a variable or struct field, an enum member, a brace, a designated
# initialiser.
_C_DECL = re.compile(
    r"^((const )?N( N)*( \*)? ?N(\[[N0]\])?;|N,|-?0,|[{}]+[;,]?|N = -?0,?|\.N = [^;]*,|\{.*\},?)$")


def _tidy(parts: list[str]) -> str:
    text = " ".join(parts)
    text = re.sub(r" ([;,)\]:.])", r"\1", text)
    text = re.sub(r"(\w) ([(\[])", r"\1\2", text)
    return re.sub(r"([(\[.]) ", r"\1", text)


def shape_python(text: str) -> list[str]:
    """One shaped line per line of ``text`` (blank where a line holds no logic)."""
    shaped: dict[int, list[str]] = {}
    indented: set[int] = set()  # lines whose statement starts inside a block
    logical: list[tokenize.TokenInfo] = []
    skip = {tokenize.NL, tokenize.COMMENT, tokenize.INDENT, tokenize.DEDENT, tokenize.NEWLINE,
            tokenize.ENDMARKER}
    # Python 3.12 splits f-strings into parts; the whole f-string is one string ``S`` in the shape
    fstring_start = getattr(tokenize, "FSTRING_START", None)
    fstring_end = getattr(tokenize, "FSTRING_END", None)

    def flush() -> None:
        toks = [t for t in logical if t.type not in skip]
        if not toks:
            return
        if toks[0].string in ("import", "from") and any(t.string == "import" for t in toks):
            return
        if len(toks) == 1 and toks[0].type == tokenize.STRING:  # a docstring
            return
        if toks[0].start[1] > 0 and not (len(toks) > 1 and toks[1].string == ":"):
            indented.update(range(toks[0].start[0], toks[-1].end[0] + 1))
        in_fstring = 0
        for t in toks:
            if t.type == fstring_start:
                in_fstring += 1
                shaped.setdefault(t.start[0], []).append("S")
                continue
            if t.type == fstring_end:
                in_fstring -= 1
                continue
            if in_fstring:
                continue
            if t.type == tokenize.NAME:
                s = t.string if keyword.iskeyword(t.string) else "N"
            elif t.type == tokenize.NUMBER:
                s = "0"
            elif t.type == tokenize.STRING:
                s = "S"
            else:
                s = t.string
            shaped.setdefault(t.start[0], []).append(s)

    for tok in tokenize.generate_tokens(io.StringIO(text).readline):
        logical.append(tok)
        if tok.type in (tokenize.NEWLINE, tokenize.ENDMARKER):
            flush()
            logical = []
    flush()
    lines = [""] * (text.count("\n") + 1)
    for number, parts in shaped.items():
        line = _tidy(parts)
        decl = _PY_LOCAL_DECL if number in indented else _PY_DECL
        lines[number - 1] = "" if decl.match(line) else line
    return lines


def shape_c(text: str) -> list[str]:
    """One shaped line per line of C ``text`` (comments and preprocessor lines blank)."""
    text = re.sub(r"/\*.*?\*/", lambda m: "\n" * m.group().count("\n"), text, flags=re.S)
    lines = []
    for raw in text.split("\n"):
        line = raw.split("//")[0].strip()
        if not line or line.startswith("#"):
            lines.append("")
            continue
        parts = []
        for t in _C_TOKEN.findall(line):
            if t[0] in "\"'":
                parts.append("S")
            elif t[0].isdigit():
                parts.append("0")
            elif t[0].isalpha() or t[0] == "_":
                parts.append(t if t in _C_KEYWORDS else "N")
            else:
                parts.append(t)
        shaped = _tidy(parts)
        lines.append("" if _C_DECL.match(shaped) else shaped)
    return lines


@dataclass(frozen=True)
class Place:
    """Lines ``first``..``last`` (1-based, inclusive) of ``path`` (relative to the scanned root)."""

    path: str
    first: int
    last: int

    def __str__(self) -> str:
        return f"{self.path}:{self.first}-{self.last}"


@dataclass(frozen=True)
class Pair:
    """``lines`` shaped lines that stand at ``a`` and again at ``b``."""

    lines: int
    a: Place
    b: Place
    deliberate: bool

    def __str__(self) -> str:
        return f"{self.lines} lines: {self.a} ~ {self.b}" + (" (deliberate)" if self.deliberate else "")


def source_files(root: Path, packages: tuple[str, ...] = PACKAGES) -> list[Path]:
    """The product's source files below ``root``: git's tracked files where it is a checkout."""
    try:
        out = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard", *packages],
                             cwd=root, capture_output=True, text=True, check=True).stdout.split()
        files = [root / f for f in dict.fromkeys(out)]  # an unmerged path is listed once per stage
    except (OSError, subprocess.CalledProcessError):
        files = [p for d in packages for p in (root / d).rglob("*")]
    return sorted(p for p in files if p.suffix in SUFFIXES and p.is_file())


def _marked(lines: list[str], place: Place) -> bool:
    lo = max(0, place.first - 1 - MARKER_REACH)
    return any(MARKER.search(line) for line in lines[lo:place.last])


_HEADER = re.compile(r"^(\d+) similar lines in \d+ files$")
_PLACE = re.compile(r"^==(.+):\[(\d+):(\d+)\]$")


def scan(root: Path = ROOT, files: list[Path] | None = None, min_lines: int = MIN_LINES) -> list[Pair]:
    """Every pair of places among ``files`` (default: :func:`source_files`) that share ``min_lines`` shaped
    lines, one pair per run."""
    files = source_files(root) if files is None else files
    originals: dict[str, list[str]] = {}
    with tempfile.TemporaryDirectory(prefix="dupscan-") as tmp:
        names = []
        for f in files:
            rel = str(f.relative_to(root))
            text = f.read_text(encoding="utf-8")
            originals[rel] = text.split("\n")
            shaped = shape_python(text) if f.suffix == ".py" else shape_c(text)
            dst = Path(tmp) / rel
            dst.parent.mkdir(parents=True, exist_ok=True)
            # symilar reads every file as Python source; a shaped C file is plain lines to it as well
            dst.with_suffix(dst.suffix + ".txt").write_text("\n".join(shaped) + "\n", encoding="utf-8")
            names.append(rel + ".txt")
        proc = subprocess.run([sys.executable, "-m", "pylint.checkers.symilar", "-d", str(min_lines), *names],
                              cwd=tmp, capture_output=True, text=True, check=False)
    if proc.returncode not in (0, 1) or "TOTAL lines=" not in proc.stdout:
        raise RuntimeError(f"symilar failed ({proc.returncode}): {proc.stderr.strip()[-2000:]}")
    pairs: list[Pair] = []
    count, places = 0, []
    for line in [*proc.stdout.splitlines(), ""]:
        if m := _HEADER.match(line):
            count, places = int(m.group(1)), []
        elif m := _PLACE.match(line):
            places.append(Place(m.group(1).removesuffix(".txt"), int(m.group(2)) + 1, int(m.group(3))))
        elif places:
            for i, a in enumerate(places):
                for b in places[i + 1:]:
                    ok = _marked(originals[a.path], a) and _marked(originals[b.path], b)
                    pairs.append(Pair(count, a, b, ok))
            places = []
    return _merge(pairs)


def _merge(pairs: list[Pair]) -> list[Pair]:
    """One pair per two overlapping places (symilar lists each shifted window of a long run)."""
    kept: list[Pair] = []
    for p in sorted(pairs, key=lambda p: -p.lines):
        if not any((_overlap(p.a, q.a) and _overlap(p.b, q.b)) or (_overlap(p.a, q.b) and _overlap(p.b, q.a))
                   for q in kept):
            kept.append(p)
    return sorted(kept, key=lambda p: (p.a.path, p.a.first))


def _overlap(x: Place, y: Place) -> bool:
    return x.path == y.path and x.first <= y.last and y.first <= x.last


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tools.dupscan", description=__doc__.split("\n\n")[0])
    ap.add_argument("packages", nargs="*", default=list(PACKAGES),
                    help="folders to scan (default: %(default)s)")
    ap.add_argument("--min-lines", type=int, default=MIN_LINES,
                    help="shaped lines that make a pair (default %(default)s)")
    ns = ap.parse_args(argv)
    pairs = scan(ROOT, source_files(ROOT, tuple(ns.packages)), ns.min_lines)
    for p in pairs:
        print(p)
    bad = [p for p in pairs if not p.deliberate]
    print(f"{len(pairs)} pairs, {len(bad)} not marked 'deliberate duplicate: <reason>'")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
