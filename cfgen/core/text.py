"""Rules for the spec's free text and names, and escapers for where text lands.

Nothing a user types reaches a generated file verbatim: expressions are printed
from their parsed tree (`expr.Expr.canonical`), names are plain identifiers, and
free text (units) must be made of `SAFE_TEXT` characters, without the sequences
in `FORBIDDEN_SEQUENCES`, and at most `MAX_UNIT` characters long. The escapers
below are a second line of defence: templates pass every free-text value
through the one for its context (`c_comment`, `c_string`, `markdown`), so even a
`Spec` built by hand in Python, past the reader's checks, cannot break a file.

Names (the spec's `name`, which prefixes every C symbol and names the files,
and the state names) must be ASCII identifiers, no C keyword, no C standard
header's name (`math` would make `math.h`, shadowing the system header through
the folder's include path) and no CMake reserved target name, compared
case-insensitively because file systems may be. See docs/expressions.md.
"""

from __future__ import annotations

import re
import string

from cfgen.core.errors import SpecError

# Free text: printable ASCII except \ (line splices), ? (trigraphs), " (string literals),
# # (preprocessor, Markdown headings), $ ` { } | < > & (Make, Markdown, Jinja, HTML).
SAFE_TEXT = frozenset(string.ascii_letters + string.digits + " _.,:;+-*/^()[]%'~=!@")
FORBIDDEN_SEQUENCES = ("/*", "*/", "//")  # open or close a C comment
MAX_UNIT = 32
MAX_EXTERNAL = 31  # significant characters of an external identifier in C99 (5.2.4.1)
# The suffixes of every external identifier (functions) a generated folder defines: each is
# name + suffix, so with MAX_NAME all fit C99's 31 significant characters of an external name.
EXTERNAL_SUFFIXES = ("_init", "_output", "_step", "_derivative", "_plant")
MAX_NAME = MAX_EXTERNAL - max(len(s) for s in EXTERNAL_SUFFIXES)  # 20: NAME_derivative is 31 long
MAX_STATE = 16
# Endings cfgen itself puts after a name (NAME_sim.h, target NAME_plant, PAPER_PLANT_H, NAME_EXAMPLE_SRCS):
# a controller whose name ends in one would collide with the controller named without it, side by side
# (`paper_plant` against `paper`'s plant model). Compared case-insensitively; tests/codegen/test_injection.py
# derives the list from the files a build renders.
RESERVED_ENDINGS = {  # ending -> what of the controller named without it the name would collide with
    "_sim": "{s}_sim.h, the CMake target {s}_sim, the header guard {S}_SIM_H",
    "_plant": "{s}_plant.h, the CMake target {s}_plant, the header guard {S}_PLANT_H",
    "_example": "the Make variable {s}_EXAMPLE_SRCS",
}

# C99, C11 and C23 standard headers (without .h): a generated NAME.h must not shadow one.
C_HEADERS = frozenset(
    "assert complex ctype errno fenv float inttypes iso646 limits locale math setjmp signal stdalign "
    "stdarg stdatomic stdbit stdbool stdckdint stddef stdint stdio stdlib stdnoreturn string tgmath "
    "threads time uchar wchar wctype".split()
)
# Target names CMake reserves (policy CMP0037 and the generators' own targets), lower case.
CMAKE_RESERVED = frozenset(
    "all all_build clean depend edit_cache help install install_build list_install_components package "
    "package_source preinstall rebuild_cache run_tests test zero_check continuous experimental nightly "
    "nightlymemorycheck".split()
)
C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if inline int "
    "long register restrict return short signed sizeof static struct switch typedef union unsigned void "
    "volatile while _Bool _Complex _Imaginary".split()
)
_IDENT = re.compile(r"[A-Za-z][A-Za-z0-9_]*\Z")
MAX_NESTING = 16  # lists and inline tables in TOML text; a spec needs 3 (inline rbf = {centers = [[...]]})
# A TOML string or comment, to the end of the text or line when unterminated (so never scanned twice).
_TOML_STRING = re.compile(r'"""(?:[^\\]|\\.)*?(?:"""(?:""?(?!"))?|\Z)|\'\'\'.*?(?:\'\'\'(?:\'\'?(?!\'))?|\Z)'
                          r'|"(?:[^"\\\n]|\\.)*+"?|\'[^\'\n]*+\'?|#[^\n]*', re.S)


def show(value: object, limit: int = 40) -> str:
    """A short, one-line, ASCII rendering of a user's value for an error message."""
    if not isinstance(value, str):
        return repr(value)[:limit]
    s = "".join(c if " " <= c <= "~" else repr(c)[1:-1] for c in value)
    return "'" + (s if len(s) <= limit else s[: limit - 3] + "...") + "'"


def check_text(value: object, where: str, limit: int = MAX_UNIT) -> str:
    """Free text (a unit): a string of SAFE_TEXT characters, no comment marker, at most `limit` long."""
    if not isinstance(value, str):
        raise SpecError(where, f"expected a string, got {type(value).__name__}")
    if len(value) > limit:
        raise SpecError(where, f"{show(value)} is longer than {limit} characters")
    for i, c in enumerate(value):
        if c not in SAFE_TEXT:
            what = f"character {c!r}" if c.isprintable() and ord(c) < 128 else f"character U+{ord(c):04X}"
            raise SpecError(where, f"{show(value)}: {what} at column {i + 1} is not allowed in free text "
                                   "(letters, digits, space and _.,:;+-*/^()[]%'~=!@ only)")
    found = sorted((value.index(seq), seq) for seq in FORBIDDEN_SEQUENCES if seq in value)
    if found:
        col, seq = found[0]
        raise SpecError(where, f"{show(value)}: '{seq}' at column {col + 1} is not allowed in free text "
                               "(it opens or closes a C comment)")
    return value


def check_nesting(src: str, where: str, limit: int = MAX_NESTING) -> str:
    """TOML text whose lists and inline tables nest at most `limit` deep (strings and comments
    skipped), before a parser sees it: the parsers recurse once a level, so 600 brackets were a
    RecursionError, at a depth that depends on the Python version."""
    depth, line = 0, 1
    for m in re.finditer(r"[\[\]{}\n]|" + _TOML_STRING.pattern, src, re.S):
        c = m.group()
        if c == "\n":
            line += 1
        elif c in "[{":
            depth += 1
            if depth > limit:
                raise SpecError(where, f"line {line}: lists or tables nested deeper than {limit} levels "
                                       "(a spec needs 3 at most)")
        elif c in "]}":
            depth = max(depth - 1, 0)
        else:
            line += c.count("\n")
    return src


def check_name(value: object, where: str, what: str = "name", limit: int = MAX_NAME,
               file_name: bool = True) -> str:
    """A spec name or state name: an ASCII identifier, no C keyword; a name that also names files and
    build targets (`file_name`: the spec's name) is no C standard header or reserved CMake target."""
    if not isinstance(value, str) or not _IDENT.match(value):
        raise SpecError(where, f"{show(value)} is not a plain C identifier (ASCII letters, digits and _, "
                               f"starting with a letter), as a {what} must be")
    if len(value) > limit:
        raise SpecError(where, f"{show(value)} is longer than {limit} characters (the limit for a {what})")
    low = value.lower()
    if value in C_KEYWORDS:
        raise SpecError(where, f"{show(value)} is not a plain C identifier: it is a C keyword")
    if not file_name:
        return value
    if low in C_HEADERS:
        raise SpecError(where, f"{show(value)} is not usable as a {what}: {low}.h is a C standard header "
                               "and a generated file of that name would shadow it")
    if low in CMAKE_RESERVED:
        raise SpecError(where, f"{show(value)} is not usable as a {what}: it is a reserved CMake target name")
    ending = next((e for e in RESERVED_ENDINGS if low.endswith(e)), None)
    if ending is not None:
        stem = value[:-len(ending)]
        clash = RESERVED_ENDINGS[ending].format(s=stem, S=macro_prefix(stem))
        raise SpecError(where, f"{show(value)} is not usable as a {what}: it ends in {ending}, which cfgen puts "
                               f"after a name; beside a controller {show(stem)} it would collide with {clash}")
    return value


def macro_prefix(name: str) -> str:
    """The prefix of a spec's C macros: its name in upper case (`paper` -> `PAPER_N`, `PAPER_H`)."""
    return name.upper()


def check_macro_name(value: str, where: str, others: tuple[str, ...] = ()) -> str:
    """A spec's name against the names of controllers built beside it (`others`): two names equal
    once upper-cased (`Paper`, `paper`) would define the same macros and header guards (PAPER_N,
    PAPER_H: a firmware including both headers would silently get only one)."""
    up = macro_prefix(value)
    clash = next((o for o in others if o != value and macro_prefix(o) == up), None)
    if clash is not None:
        raise SpecError(where, f"{show(value)} collides with {show(clash)} once upper-cased: both would define "
                               f"the macros {up}_N, ... and the header guard {up}_H")
    return value


# -- escapers: each makes any string safe in its context (valid spec text passes unchanged) --
def _unicode(c: str) -> str:
    return f"U+{ord(c):04X}"


def c_comment(s: str) -> str:
    """Text safe inside a C block comment on one line: no */, /*, //, ??, backslash or control."""
    out = "".join(c if " " <= c <= "~" and c != "\\" else _unicode(c) for c in str(s))
    for seq, rep in (("*/", "* /"), ("/*", "/ *"), ("//", "/ /"), ("??", "? ?")):
        while seq in out:
            out = out.replace(seq, rep)
    return out


def c_string(s: str) -> str:
    """The body of a C string literal (without the quotes) that reads back as `s`'s ASCII text."""
    out = []
    for c in str(s):
        if c in '"\\?':
            out.append("\\" + c)  # \? also defuses trigraphs
        elif " " <= c <= "~":
            out.append(c)
        else:
            out.extend(f"\\{b:03o}" for b in c.encode("utf-8"))
    return "".join(out)


_MD_SPECIAL = set("\\`*_{}[]()<>#+-.!|$&~")


def markdown(s: str) -> str:
    """Text safe in Markdown prose or a table cell: punctuation backslash-escaped, controls shown."""
    return "".join("\\" + c if c in _MD_SPECIAL else c if c.isprintable() else _unicode(c) for c in str(s))
