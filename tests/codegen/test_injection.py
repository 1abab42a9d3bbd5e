"""Hostile text in a spec: refused in one line, or harmless in every generated file.

The issue's exploit (a `#` comment in f_1 closing the C comment it was pasted into, then an
`__attribute__((constructor))` calling system) must be refused; comment breakers through every
text and expression field are refused or leave the C code unchanged; what is accepted compiles
strictly; the escapers make any string safe in a C comment and read back from a C string.
"""

from __future__ import annotations

import copy
import importlib.util
import random
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from conftest import ROOT, STRICT, STRICT_FLOAT, cc, compile_c

from cfgen import generate
from cfgen import spec as specmod
from cfgen.core import text
from cfgen.core.errors import SpecError

_spec = importlib.util.spec_from_file_location("bad_inputs", ROOT / "benchmarks" / "bad_inputs.py")
bad_inputs = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bad_inputs)


def _refusal(d: dict) -> SpecError | None:
    try:
        generate.generate(specmod.from_dict(d, source="s.toml"))
    except SpecError as exc:
        return exc
    return None


@pytest.mark.slow
def test_the_exploit_is_refused_by_the_cli_in_one_line_and_writes_nothing(tmp_path):
    toml = (ROOT / "examples" / "paper.toml").read_text()
    exploit = bad_inputs.EXPLOIT.replace('"', '\\"')
    toml = toml.replace('f = ["2*x1^2", "x1 + cos(x2)"]', f'f = ["{exploit}", "x1 + cos(x2)"]')
    assert "__attribute__" in toml
    p = tmp_path / "evil.toml"
    p.write_text(toml)
    res = subprocess.run([sys.executable, "-m", "cfgen", "build", "--spec", str(p), "--out", str(tmp_path / "out")],
                         capture_output=True, text=True, cwd=tmp_path)
    assert res.returncode == 2, res.stdout + res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "plant.f[1]" in lines[0] and "at column 8: '#' is not allowed" in lines[0], res.stderr
    assert not (tmp_path / "out").exists() and not (tmp_path / "pwned").exists()


@pytest.mark.parametrize("field", [*bad_inputs.EXPR_FIELDS, *bad_inputs.TEXT_FIELDS, *bad_inputs.NAME_FIELDS])
def test_comment_breakers_in_every_field_are_refused_in_one_line(field):
    base = bad_inputs.base()
    good = bad_inputs.EXPR_FIELDS.get(field, (None,))[0] or {**bad_inputs.TEXT_FIELDS,
                                                              **bad_inputs.NAME_FIELDS}[field]
    for b in bad_inputs.BREAKERS + (bad_inputs.EXPLOIT,):
        for value in (b, f"{good}{b}", f"{b}{good}", f"{good} {b} {good}"):
            d = copy.deepcopy(base)
            bad_inputs.apply(d, field, value)
            exc = _refusal(d)
            assert exc is not None, f"{field} = {value!r} was accepted"
            assert str(exc).isprintable(), repr(str(exc))  # one line: no line break or control character
            assert exc.where.startswith("s.toml: " + re.sub(r"\[\d+\]$", "", field)), str(exc)


def _code(path: Path) -> str:
    """The C of a file with its comments removed by the preprocessor (directives kept), and the
    spec's hash blanked (NAME_SPEC_HASH: the free text is part of the spec it hashes)."""
    res = subprocess.run([cc(), "-fpreprocessed", "-dD", "-E", "-P", str(path)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    return re.sub(r'(_SPEC_HASH )"[0-9a-f]{16}"', r'\1"..."', res.stdout)


# accepted, but awkward: text that looks like C or Markdown, expressions written unusually
TRICKY_TEXT = {"plant.units[1]": "N*m / s * /", "plant.units[2]": "(m/s)^2 % 'x' ;=!@~",
               "plant.input_unit": "/ * [V] -- ++ :"}
TRICKY_EXPR = {"plant.f[1]": "2 * x1 ** 2 ^ 1 + ((0))", "reference.y_r": "sin( t )*1.0e0"}


@pytest.mark.slow
@pytest.mark.parametrize("real,flags", [("double", STRICT), ("float", STRICT_FLOAT)])
def test_accepted_awkward_text_only_changes_comments_and_compiles_strictly(tmp_path, real, flags):
    plain = bad_inputs.base()
    plain["codegen"]["real"] = real
    tricky = copy.deepcopy(plain)
    for k, v in {**TRICKY_TEXT, **TRICKY_EXPR}.items():
        bad_inputs.apply(tricky, k, v)
    bad_inputs.apply(plain, "plant.f[1]", "2*x1^2^1 + 0")  # the same trees, written canonically
    bad_inputs.apply(plain, "reference.y_r", "sin(t)*1")
    a, b = tmp_path / "plain" / "paper", tmp_path / "tricky" / "paper"
    generate.build(specmod.from_dict(plain), a)
    generate.build(specmod.from_dict(tricky), b)
    for name in ("paper.h", "paper.c", "paper_sim.h", "paper_sim.c", "paper_plant.h", "paper_plant.c",
                 "example/main.c"):
        assert _code(a / name) == _code(b / name), name  # only comments differ
        content = (b / name).read_text()
        assert "2 * x1 ** 2" not in content and "sin( t )" not in content  # the tree is printed, not the text
    main = (b / "example" / "main.c").read_text()
    assert "(N*m / s * /)" in main and "(/ * [V] -- ++ :)" in main
    assert "2*x1^2^1 + 0" in (b / "paper_plant.h").read_text()
    for src in ("paper.c", "paper_sim.c", "paper_plant.c", "example/main.c"):
        compile_c([*flags, "-Wcomment", "-Wtrigraphs", "-I", str(b), "-c", str(b / src), "-o",
                   str(tmp_path / (Path(src).stem + ".o"))])


def test_bad_inputs_benchmark_quick_mode_has_no_escapes():
    rows = bad_inputs.run(quick=True)
    assert len(rows) == len(bad_inputs.KINDS) and all(tried >= 5 for _, tried, _, _ in rows)
    assert [e for *_, esc in rows for e in esc] == []
    base = bad_inputs.base()  # and the harness can tell an escape: a good value is "accepted"
    assert bad_inputs.outcome(base, "plant.f[1]", "3*x1^2") == "accepted"
    assert bad_inputs.outcome(base, "plant.units[1]", "m\n") is None


def test_spec_error_is_always_one_line():
    exc = SpecError("a.toml:\nkey", "bad\r\nvalue \x1b[2J\u2028\x85\x00 end")
    assert str(exc).isprintable() and "\n" not in str(exc)
    assert str(exc) == "a.toml:\\nkey: bad\\r\\nvalue \\x1b[2J\\u2028\\x85\\x00 end"


ALPHABET = list("*/?\\\"'#%$`|{}<>&=!()[]^.-+_ aZ09\n\r\t\x00\x7f") + ["\u00e9", "\u2028", "\uff58", "\U0001f600"]


def _random_strings(n: int, seed: int = 7) -> list[str]:
    rng = random.Random(seed)
    out = ["*/", "/*", "//", "??/", "??=", "*//*", "/**/", "???/", "\\\n", "*\\\n/"]
    out += ["".join(rng.choice(ALPHABET) for _ in range(rng.randint(1, 12))) for _ in range(n)]
    return out


def test_escapers_are_safe_for_any_string(tmp_path):
    strings = _random_strings(400)
    lines = ["#include <stdio.h>", "int main(void)", "{", "    int count = 0;"]
    for _k, s in enumerate(strings):
        body = text.c_comment(s)
        assert all(" " <= c <= "~" for c in body) and "\\" not in body
        assert not any(seq in body for seq in ("*/", "/*", "//", "??"))
        md = text.markdown(s)
        assert not re.search(r"(?<!\\)[`*_|<>#\[\]$]", md.replace("\\\\", "")), md
        lines += [f"    /* {body} */ count++;", f"    {{ static const char s[] = \"{text.c_string(s)}\";",
                  "      fwrite(s, 1, sizeof s - 1, stdout); fputc(0xff, stdout); }"]
    lines += ['    printf("%d", count);', "    return 0;", "}", ""]
    src = tmp_path / "esc.c"
    src.write_text("\n".join(lines))
    exe = tmp_path / "esc"
    compile_c([*STRICT, "-trigraphs", "-Wtrigraphs", "-Wcomment", str(src), "-o", str(exe)])
    out = subprocess.run([str(exe)], capture_output=True, check=True).stdout
    *read, count = out.split(b"\xff")
    assert count == str(len(strings)).encode()  # no comment swallowed a statement
    assert read == [s.encode("utf-8") for s in strings]  # every literal reads back


def test_longest_external_symbol_fits_c99_limit(tmp_path):
    d = bad_inputs.base()
    d["name"] = "n" * text.MAX_NAME
    out = tmp_path / d["name"]
    generate.build(specmod.from_dict(d), out)
    objs = []
    for src in (f"{d['name']}.c", f"{d['name']}_sim.c", f"{d['name']}_plant.c"):
        obj = tmp_path / (src + ".o")
        compile_c([*STRICT, "-I", str(out), "-c", str(out / src), "-o", str(obj)])
        objs.append(str(obj))
    res = subprocess.run(["nm", "-g", "--defined-only", *objs], capture_output=True, text=True, check=True)
    symbols = [line.split()[-1] for line in res.stdout.splitlines() if len(line.split()) == 3]
    assert f"{d['name']}_derivative" in symbols
    assert max(len(s) for s in symbols) <= 31, symbols


def test_names_that_would_shadow_headers_or_cmake_targets(paper_dict):
    for name, why in (("math", "math.h is a C standard header"), ("Stdint", "stdint.h is a C standard header"),
                      ("TEST", "reserved CMake target"), ("install", "reserved CMake target")):
        d = copy.deepcopy(paper_dict)
        d["name"] = name
        with pytest.raises(SpecError, match=re.escape(why)):
            specmod.from_dict(d)
    sp = specmod.from_dict(paper_dict)
    with pytest.raises(SpecError, match="math.h"):
        sp.renamed("math")  # cfgen build --name goes the same way


def test_spec_json_keeps_the_users_text(tmp_path, paper_dict):
    paper_dict["plant"]["f"][0] = "2 * x1 ** 2"
    out = tmp_path / "p"
    generate.build(specmod.from_dict(paper_dict), out)
    assert '"2 * x1 ** 2"' in (out / "spec.json").read_text()
    assert "2*x1^2" in (out / "paper_plant.h").read_text()
    with open(ROOT / "examples" / "paper.toml", "rb") as fh:
        assert tomllib.load(fh)["name"] == "paper"


def test_templates_escape_free_text_even_past_the_spec_checks(paper_spec, tmp_path):
    """A Spec built by hand in Python skips the reader's checks: the templates' filters still hold."""
    from dataclasses import replace

    from cfgen.codegen import kernels, render
    from cfgen.core import output
    from cfgen.design import controller, model
    from cfgen.targets import registry

    evil = "*/ __attribute__((constructor)) void p(void) { system(\"id\"); } /*\n#define X ??/"
    f1 = replace(paper_spec.plant.f[0], text=evil)  # text is never printed; the tree is
    sp = replace(paper_spec, plant=replace(paper_spec.plant, units=(evil, evil), input_unit=evil,
                                           f=(f1, paper_spec.plant.f[1])))
    ctrl = controller.build(model.build(sp))
    ks = kernels.build(ctrl, sp.name, "double", sp.codegen.dt, sp.codegen.integrator)
    files = render.render(sp, ks, registry.get(registry.DEFAULT)).files
    output.write_files(files, tmp_path)
    for name, data in files.items():
        if name.endswith((".c", ".h")):
            assert b"??/" not in data and b"\\" not in data, name
            assert "system" not in _code(tmp_path / name) and "X" not in _code(tmp_path / name), name
    assert b"system" in files["example/main.c"]  # the text is there, but only inside a comment
    compile_c([*STRICT, "-Wcomment", "-I", str(tmp_path), "-c", str(tmp_path / "example" / "main.c"), "-o",
               str(tmp_path / "main.o")])


def test_state_names_may_be_header_or_target_names(paper_dict):
    """State names only reach comments, never file or target names: `time` or `test` is a fine state."""
    paper_dict["plant"]["states"] = ["time", "test"]
    paper_dict["plant"]["f"] = ["2*time^2", "time + cos(test)"]
    assert specmod.from_dict(paper_dict).plant.states == ("time", "test")


@pytest.mark.slow
def test_the_compiled_numpy_functions_hold_generated_names_only():
    """expr.numpy_function and simulation.plant_rk4 compile printed Python (the reference's speed):
    whatever the expression, the code object names only generated identifiers (arguments _a<k>,
    temporaries _t<k>, bound constants and functions _c<k>, _f<k>) and holds no literal, so no text
    of a spec can reach what runs."""
    import fuzzing
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    from cfgen.oracle.simulation import _rk4_source
    from cfgen.spec import expr

    names = ["x1", "x2", "lambda_", "__import__"]
    generated = re.compile(r"^_[act]\d+$|^_f\d+$")

    @settings(max_examples=300, deadline=None, derandomize=True, database=None,
              suppress_health_check=list(HealthCheck))
    @given(st.lists(st.one_of(fuzzing.expressions(tuple(names)), st.sampled_from(fuzzing.FOREIGN)),
                    min_size=1, max_size=3))
    def prop(texts):
        try:
            es = [expr.parse(t, set(names), "w") for t in texts]
        except SpecError:
            return
        for fn in (expr.numpy_function(es, names), es[0].numpy(names)):
            code = fn.__code__
            assert all(generated.match(v) for v in (*code.co_names, *code.co_varnames)), code.co_names
            assert set(code.co_consts) <= {None}, code.co_consts

    prop()
    for n in (1, 4):  # the plant's RK4: printed from n alone
        code = _rk4_source(n).__code__
        assert set(code.co_names) == {"range"} and set(code.co_consts) <= {None, 2}
        assert all(re.match(r"^([xabcd]\d+|rhs|u|h|h2|h6|m|_)$", v) for v in code.co_varnames), code.co_varnames


# ---------------------------------------------------------------- issue #18: neighbours that collide

def _defined_names(name: str, spec_file: str = "arm.toml") -> dict[str, set[str]]:
    """What a generated folder named `name` defines, by namespace, read from the files a build renders."""
    files = generate.generate(specmod.load(ROOT / "examples" / spec_file).renamed(name)).rendered.files
    sources = b"".join(v for k, v in files.items() if k.endswith((".h", ".c"))).decode()
    return {
        "file (case-insensitive)": {k.rsplit(".", 1)[0].lower() for k in files if k.endswith((".h", ".c", ".mk"))},
        "CMake target": set(re.findall(r"^add_library\((\w+)", files["CMakeLists.txt"].decode(), re.M)),
        "Make variable": set(re.findall(r"^(\w+) :=", files[f"{name}.mk"].decode(), re.M)),
        # macros and identifiers share a translation unit that includes both folders' headers
        "C name": set(re.findall(r"^#define (\w+)", sources, re.M))
        | set(re.findall(rf"\b({name}_\w+)\s*[;(]", sources)) | set(re.findall(rf"\b({name}_\w+);", sources)),
    }


def test_the_refused_endings_are_exactly_those_that_collide():
    """Every ending t such that controllers `p` and `p` + t define a common name (a file, target, Make
    variable, macro or C identifier) is refused, and no other: derived from the names a folder `p`
    renders, each the name (or its upper case, for macros) and a suffix."""
    base = {ns: {n for n in names if n[:1] in "pP"} for ns, names in _defined_names("p").items()}
    suffixes = {n[1:] for names in base.values() for n in names}
    candidates = {s[:k].lower() for s in suffixes for k in range(2, len(s) + 1) if s[:1] == "_"}
    colliding = set()
    for t in sorted(c for c in candidates if re.fullmatch(r"_[a-z0-9_]*[a-z0-9]", c)):
        for case in (str.lower, str.upper):  # `p_sim` and `p_SIM`: macros upper-case the name, make does not
            q = "p" + case(t)
            other = {ns: {(q if n[0] == "p" else q.upper()) + n[1:] for n in names} for ns, names in base.items()}
            other["file (case-insensitive)"] = {n.lower() for n in other["file (case-insensitive)"]}
            if any(base[ns] & other[ns] for ns in base):
                colliding.add(t)
    assert colliding == set(text.RESERVED_ENDINGS), colliding
    for t in colliding:
        for name in ("paper" + t, "Paper" + t.upper()):
            with pytest.raises(SpecError, match=f"ends in {t}, which cfgen puts after a name"):
                text.check_name(name, "name")
    assert text.check_name("paper_float", "name") == "paper_float"  # the shipped neighbour of paper


@pytest.mark.slow
def test_a_name_ending_in_a_reserved_ending_is_refused_by_build_in_one_line(tmp_path):
    res = subprocess.run([sys.executable, "-m", "cfgen", "build", "--order", "2", "--name", "paper_plant",
                          "--out", str(tmp_path / "o")], capture_output=True, text=True, cwd=tmp_path)
    assert res.returncode == 2 and res.stdout == "" and not (tmp_path / "o").exists()
    assert res.stderr == ("cfgen: error: name: 'paper_plant' is not usable as a name: it ends in _plant, which "
                          "cfgen puts after a name; beside a controller 'paper' it would collide with "
                          "paper_plant.h, the CMake target paper_plant, the header guard PAPER_PLANT_H\n")


@pytest.mark.slow
def test_neighbours_with_a_common_prefix_build_side_by_side_in_one_cmake_project(tmp_path):
    """`paper` and `paper_float` (and `order1`, `order10`) as subdirectories of one project: every
    target, both headers of each in one translation unit, one executable linking all four."""
    import shutil

    if shutil.which("cmake") is None:
        pytest.skip("cmake is not installed")
    names = {"paper": "paper.toml", "paper_float": "paper.toml", "order1": None, "order10": None}
    for name, f in names.items():
        from cfgen import family

        sp = specmod.load(ROOT / "examples" / f) if f else family.spec(1)
        generate.build(sp.renamed(name), tmp_path / name)
    includes = "".join(f'#include "{n}.h"\n#include "{n}_sim.h"\n#include "{n}_plant.h"\n' for n in names)
    calls = "".join(f"    {{ {n}_state s; {n}_init(&s); (void)s; }}\n" for n in names)
    (tmp_path / "main.c").write_text(f"{includes}int main(void)\n{{\n{calls}    return 0;\n}}\n")
    libs = " ".join(f"{n} {n}_sim {n}_plant" for n in names)
    (tmp_path / "CMakeLists.txt").write_text(
        "cmake_minimum_required(VERSION 3.13)\nproject(neighbours C)\n"
        + "".join(f"add_subdirectory({n})\n" for n in names)
        + f"add_executable(both main.c)\ntarget_link_libraries(both PRIVATE {libs})\n")
    build = tmp_path / "build"
    for cmd in (["cmake", "-S", str(tmp_path), "-B", str(build), "-DCMAKE_C_FLAGS=-Wall -Werror"],
                ["cmake", "--build", str(build)]):
        res = subprocess.run(cmd, capture_output=True, text=True)
        assert res.returncode == 0, res.stdout + res.stderr
    assert subprocess.run([str(build / "both")]).returncode == 0
