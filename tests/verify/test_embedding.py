"""The embedding kit of a generated folder, used for real: CMake, the Makefile fragment, example/main.c.

- CMake: a firmware-like parent project `add_subdirectory`s a committed generated folder and
  links the static library NAME (host gcc, Unix Makefiles); the same folder is configured
  alone for the Cortex-M4F with an arm-none-eabi toolchain file.
- Make: a tiny Makefile includes NAME.mk from a vendored copy and builds a closed-loop
  program from $(NAME_SRCS) and $(NAME_PLANT_SRCS).
- example/main.c compiles with strict flags on the host (and links) and for the Cortex-M4F.
"""

from __future__ import annotations

import json
import math
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from conftest import ROOT, STRICT, STRICT_FLOAT, compile_c

from cfgen import generate
from cfgen.app import shipped
from cfgen.codegen import render
from cfgen.targets import registry, sizes

FOLDERS = sorted(shipped.SHIPPED)
WARNINGS = "-Wall -Wextra -pedantic -Werror"

# A closed loop of the controller with its plant (Euler, 2 s): the host "firmware" of the tests.
APP = r"""
#include <stdio.h>
#include <math.h>
#include "NAME.h"
#include "NAME_plant.h"
int main(void)
{
    NAME_state s;
    NAME_real x[NAME_N] = {0}, dx[NAME_N], u = 0;
    long k, refused = 0;
    int i;
    NAME_init(&s);
    for (k = 0; k < 2000; k++) {
        if (NAME_step(&s, x, (NAME_real)sin((double)k * (double)NAME_DT), &u) & NAME_ERR_MASK)
            refused++;
        NAME_plant(x, u, dx);
        for (i = 0; i < NAME_N; i++)
            x[i] += NAME_DT * dx[i];
    }
    printf("%ld %.9g\n", refused, (double)x[0]);
    return 0;
}
"""


def run(cmd: list[str], cwd: Path | None = None) -> str:
    assert shutil.which(cmd[0]), f"{cmd[0]} not on PATH: scripts/setup must install it"
    res = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, f"{' '.join(map(str, cmd))}\n{res.stdout}\n{res.stderr}"
    return res.stdout


def check_app_output(out: str) -> None:
    refused, x1 = out.split()
    assert refused == "0" and abs(float(x1) - math.sin(2.0)) < 0.3, out


def app_source(name: str) -> str:
    return re.sub(r"NAME_(N|DT|ERR_MASK)\b", name.upper() + r"_\1", APP).replace("NAME", name)


FIRMWARE = r"""
#include <stdio.h>
#include "paper.h"
int main(void)
{
    paper_state s;
    const paper_real x[PAPER_N] = {0.1, -0.2};
    paper_real u = 0;
    paper_status status;
    paper_init(&s);
    status = paper_step(&s, x, 0.0, &u);
    printf("%d %.17g\n", (int)status, u);
    return 0;
}
"""


@pytest.mark.slow
def test_cmake_add_subdirectory(tmp_path):
    """A parent project links `paper` into its program; `paper_plant` is built only for `sim`."""
    (tmp_path / "firmware.c").write_text(FIRMWARE)
    (tmp_path / "sim.c").write_text(app_source("paper"))
    (tmp_path / "CMakeLists.txt").write_text(
        "cmake_minimum_required(VERSION 3.13)\nproject(firmware C)\n"
        f'add_subdirectory("{ROOT / "generated" / "paper"}" paper)\n'
        "add_executable(firmware firmware.c)\ntarget_link_libraries(firmware PRIVATE paper)\n"
        "add_executable(sim EXCLUDE_FROM_ALL sim.c)\ntarget_link_libraries(sim PRIVATE paper_plant)\n")
    build = tmp_path / "build"
    run(["cmake", "-S", str(tmp_path), "-B", str(build), "-G", "Unix Makefiles",
         f"-DCMAKE_C_FLAGS={WARNINGS}", "-DCMAKE_EXPORT_COMPILE_COMMANDS=ON"])
    run(["cmake", "--build", str(build), "-j", "2"])
    assert run([str(build / "firmware")]).split() == ["0", "5.75"]
    lib = build / "paper" / "libpaper.a"
    assert run(["ar", "t", str(lib)]).split() == ["paper.c.o"]      # the controller only
    assert not (build / "paper" / "libpaper_plant.a").exists()     # the plant only when asked for
    commands = json.loads((build / "compile_commands.json").read_text())
    ctl = [c["command"] for c in commands if c["file"].endswith("/paper.c")]
    assert ctl and "-std=c99" in ctl[0]
    run(["cmake", "--build", str(build), "--target", "sim"])
    assert run(["ar", "t", str(build / "paper" / "libpaper_plant.a")]).split() == ["paper_plant.c.o"]
    check_app_output(run([str(build / "sim")]))


@pytest.mark.slow
def test_cmake_cross_build_for_cortex_m4(tmp_path):
    """The folder alone as a CMake project, cross-compiled: the float library uses no double."""
    name = "paper_float"
    toolchain = tmp_path / "arm.cmake"
    toolchain.write_text(
        "set(CMAKE_SYSTEM_NAME Generic)\nset(CMAKE_SYSTEM_PROCESSOR arm)\n"
        "set(CMAKE_C_COMPILER arm-none-eabi-gcc)\nset(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)\n"
        f'set(CMAKE_C_FLAGS_INIT "{" ".join(registry.get("cortex-m4").cpu_flags)}")\n')
    build = tmp_path / "build"
    run(["cmake", "-S", str(ROOT / "generated" / name), "-B", str(build), "-G", "Unix Makefiles",
         f"-DCMAKE_TOOLCHAIN_FILE={toolchain}", "-DCMAKE_BUILD_TYPE=Release",
         f"-DCMAKE_C_FLAGS=-Wdouble-promotion -Wconversion {WARNINGS}"])
    run(["cmake", "--build", str(build), "-j", "2"])
    undefined = run(["arm-none-eabi-nm", "-u", str(build / f"lib{name}.a")]).split()
    assert "expf" in undefined and not sizes.double_precision_symbols(undefined), undefined


MAKEFILE = """\
include vendor/NAME/NAME.mk
CFLAGS = -O2 {flags} $(NAME_CFLAGS)

app: main.c $(NAME_SRCS) $(NAME_PLANT_SRCS) $(NAME_HDRS)
\t$(CC) $(CFLAGS) -o $@ main.c $(NAME_SRCS) $(NAME_PLANT_SRCS) $(NAME_LDLIBS)
"""


@pytest.mark.parametrize("name", ["paper", "paper_float"])
def test_makefile_fragment(tmp_path, name):
    shutil.copytree(ROOT / "generated" / name, tmp_path / "vendor" / name)
    flags = " ".join(STRICT_FLOAT if name.endswith("float") else STRICT)
    (tmp_path / "Makefile").write_text(MAKEFILE.replace("NAME", name).format(flags=flags))
    (tmp_path / "main.c").write_text(app_source(name))
    run(["make", "-s"], cwd=tmp_path)  # no target: the fragment must not change the default goal
    check_app_output(run([str(tmp_path / "app")]))


@pytest.mark.parametrize("folder", FOLDERS)
def test_example_main_compiles(folder, tmp_path):
    d = ROOT / "generated" / folder
    real = shipped.spec_of(shipped.SHIPPED[folder]).codegen.real
    flags = STRICT_FLOAT if real == "float" else STRICT
    example = d / "example" / "main.c"
    text = example.read_text()
    assert text.count("STUB") >= 3 and f"{folder}_step(&controller" in text and f"{folder.upper()}_ERR_MASK" in text
    compile_c([*flags, "-O2", f"-I{d}", str(example), str(d / f"{folder}.c"), "-lm", "-o",
               str(tmp_path / "example")], cwd=tmp_path)
    arm = shutil.which("arm-none-eabi-gcc")
    assert arm, "arm-none-eabi-gcc not on PATH: CI must install gcc-arm-none-eabi"
    cpu = registry.get("cortex-m4").cpu_flags
    run([arm, *flags, *cpu, "-O2", f"-I{d}", "-c", str(example), "-o", str(tmp_path / "main.o")])


def test_readme_lists_every_file(paper_spec):
    files = generate.generate(paper_spec).rendered.files
    assert set(files) == {f.format(p="paper") for f in render.TEMPLATES} | {"spec.json"}
    readme = files["README.md"].decode()
    for f in files:
        assert f"`{f}`" in readme, f
    assert "sizeof(paper_state)` = 15 x 8 = 120 bytes" in readme  # 9 reals, u_last, the two counts, x_last[2], y_r_last
