"""Generated C: strict compiles, true single precision, determinism, generated/ in sync, linkage."""

from __future__ import annotations

import json
import re
import subprocess

import pytest
from conftest import ROOT, STRICT, STRICT_FLOAT, build, cc, compile_c

from cfgen import family, generate
from cfgen import spec as specmod
from cfgen.app import shipped
from cfgen.targets import registry

FOLDERS = sorted(shipped.SHIPPED)


def sources(folder):
    name = folder.name if (folder / f"{folder.name}.c").exists() else None
    assert name, f"{folder} has no {folder.name}.c"
    return folder / f"{name}.c", folder / f"{name}_sim.c", folder / f"{name}_plant.c"


@pytest.mark.slow
@pytest.mark.parametrize("folder", FOLDERS)
def test_strict_compile(folder, tmp_path):
    d = ROOT / "generated" / folder
    real = shipped.spec_of(shipped.SHIPPED[folder]).codegen.real
    flags = STRICT_FLOAT if real == "float" else STRICT
    for opt in ("-O0", "-O2"):
        compile_c([*flags, opt, "-c", *map(str, sources(d)), f"-I{d}"], cwd=tmp_path)


def test_float_build_has_no_double(tmp_path, paper_spec):
    d = build(paper_spec.renamed("pf").with_codegen(real="float"), tmp_path)
    code = "".join((d / f).read_text() for f in ("pf.c", "pf_sim.c", "pf_plant.c"))
    code = re.sub(r"/\*.*?\*/", "", code, flags=re.S)
    assert "double" not in code
    calls = set(re.findall(r"\b([a-z][a-z0-9]*)\s*\(", code))
    doubles = calls & {"exp", "log", "sqrt", "sin", "cos", "tan", "tanh", "pow", "fabs", "atan2", "fmin", "fmax"}
    assert not doubles, doubles
    assert {"expf", "cosf"} <= calls
    lits = re.findall(r"(?<![\w.])(\d+\.\d*(?:e[-+]?\d+)?|\d+e[-+]?\d+)(f?)", code)
    assert lits and all(suffix == "f" for _, suffix in lits), [x for x in lits if not x[1]][:5]
    # and the compiler agrees: any double promotion or narrowing is an error
    compile_c([*STRICT_FLOAT, "-c", str(d / "pf.c"), str(d / "pf_sim.c"), str(d / "pf_plant.c")], cwd=tmp_path)


def test_same_spec_same_bytes(paper_spec):
    a = generate.generate(paper_spec).rendered.files
    b = generate.generate(paper_spec).rendered.files
    assert a == b and "paper.c" in a


def files(d):
    return sorted(p.relative_to(d).as_posix() for p in d.rglob("*") if p.is_file())


SIZES = re.compile(r"<!-- cfgen:sizes begin \(compiler: (.*?)\) -->\n.*?<!-- cfgen:sizes end -->\n", re.S)


def comparable(name: str, data: bytes, compiler: str) -> bytes:
    """The bytes to compare: all of them, except the Cortex-M4F figures of a README or target.json
    stamped with another arm-none-eabi-gcc than the local one (they are the compiler's, not cfgen's)."""
    if name == "target.json":
        return data if json.loads(data)["compiler"] == compiler else b""
    if name != "README.md":
        return data
    text = data.decode()
    m = SIZES.search(text)
    return data if m is None or m.group(1) == compiler else SIZES.sub("", text).encode()


@pytest.mark.slow
def test_generated_folder_is_in_sync(tmp_path):
    shipped.regenerate(tmp_path)
    compiler = registry.get("cortex-m4").compiler_version()
    for folder in FOLDERS:
        fresh, committed = files(tmp_path / folder), files(ROOT / "generated" / folder)
        assert fresh == committed, folder
        for name in fresh:
            new, old = (tmp_path / folder / name).read_bytes(), (ROOT / "generated" / folder / name).read_bytes()
            if name == "README.md":  # the fresh README is stamped with the local compiler
                assert SIZES.search(new.decode()).group(1) == compiler
            assert comparable(name, new, compiler) == comparable(name, old, compiler), \
                f"generated/{folder}/{name} is stale: run `python -m cfgen.app.shipped`"


def test_size_figures_are_compared_only_under_their_compiler():
    readme = (ROOT / "generated" / "compressor" / "README.md").read_bytes()
    stamped = SIZES.search(readme.decode()).group(1)
    assert stamped.startswith("arm-none-eabi-gcc")
    changed = re.sub(rb"\| (\d+) B \|", lambda m: b"| " + str(int(m.group(1)) + 8).encode() + b" B |", readme, count=1)
    assert changed != readme
    assert comparable("README.md", changed, stamped) != comparable("README.md", readme, stamped)
    assert comparable("README.md", changed, "gcc 99") == comparable("README.md", readme, "gcc 99")
    outside = readme.replace(b"Use: call", b"Use: cal")
    assert comparable("README.md", outside, "gcc 99") != comparable("README.md", readme, "gcc 99")


def exported(obj) -> list[tuple[str, str]]:
    out = subprocess.run(["nm", str(obj)], capture_output=True, text=True, check=True).stdout
    return [(ln.split()[-2], ln.split()[-1]) for ln in out.splitlines() if len(ln.split()) >= 2]


@pytest.mark.parametrize("folder", ["paper", "order3"])
def test_no_globals_and_prefixed_symbols(folder, tmp_path):
    d = ROOT / "generated" / folder
    for src in sources(d):
        obj = tmp_path / (src.stem + ".o")
        compile_c(["-std=c99", "-O2", "-c", str(src), f"-I{d}", "-o", str(obj)])
        syms = exported(obj)
        defined = [(t, s) for t, s in syms if t not in "Uuw"]
        # no mutable data at all (no .data/.bss/common), exported text symbols all prefixed
        assert not [s for t, s in defined if t in "BbDdCcGgSs"], defined
        assert all(s.startswith(f"{folder}_") for t, s in defined if t == "T"), defined
        undefined = {s for t, s in syms if t == "U"}
        assert not undefined & {"malloc", "calloc", "realloc", "free"}, undefined


MAIN = r"""
#include <stdio.h>
#include "paper.h"
#include "order3.h"
int main(void)
{
    paper_state a; order3_state b;
    paper_real xa[PAPER_N] = {0.1, -0.2};
    order3_real xb[ORDER3_N] = {0.1, -0.2, 0.3};
    const order3_real rb[ORDER3_NR] = {0.5, 0.0};  /* reference = exact: (y_r, y_r') */
    paper_real ua; order3_real ub;
    int k;
    unsigned rc = 0u;
    paper_init(&a);
    order3_init(&b);
    for (k = 0; k < 100; k++) {
        rc |= paper_step(&a, xa, 0.5, &ua);
        rc |= order3_step(&b, xb, rb, &ub) & ~ORDER3_SATURATED;  /* |u| <= 6 clamps: a good sample */
    }
    printf("%.17g %.17g %u\n", ua, ub, rc);
    return (int)rc;
}
"""


def test_two_controllers_link_into_one_program(tmp_path):
    (tmp_path / "main.c").write_text(MAIN)
    g = ROOT / "generated"
    exe = tmp_path / "both"
    compile_c([*STRICT, "-O2", f"-I{g / 'paper'}", f"-I{g / 'order3'}", "main.c",
               str(g / "paper" / "paper.c"), str(g / "order3" / "order3.c"), "-lm", "-o", str(exe)], cwd=tmp_path)
    res = subprocess.run([str(exe)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    ua, ub, rc = res.stdout.split()
    assert rc == "0" and float(ua) != 0.0 and float(ub) != 0.0


def test_order_n_builds_for_large_n(tmp_path):
    d = build(family.spec(8), tmp_path)
    compile_c([*STRICT, "-c", str(d / "order8.c"), str(d / "order8_sim.c"), str(d / "order8_plant.c")], cwd=tmp_path)
    assert "#define ORDER8_NW 30" in (d / "order8.h").read_text()
    assert cc()


def test_header_says_all_zero_only_when_the_initial_state_is(paper_dict):
    paper_dict["rbf"]["nodes"] = 3
    header = generate.generate(specmod.from_dict(paper_dict)).rendered.files["paper.h"].decode()
    assert "initial values (the paper: all zero) and u_last" in header
    paper_dict["initial"]["theta"] = [0.5, 0]
    header = generate.generate(specmod.from_dict(paper_dict)).rendered.files["paper.h"].decode()
    assert "the spec's initial values and u_last" in header and "all zero" not in header
