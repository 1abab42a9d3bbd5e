"""What a target is: a GCC cross toolchain, CPU flags, a firmware harness and an emulator.

A `Target` is a frozen record; its methods do the work with the record's facts:
  - `measure(folder, workdir)`: cross-compile NAME.c and NAME_plant.c and return the
    `sizes.SizeReport` (flash, RAM, worst-case stack of NAME_step, undefined symbols);
  - `build_firmware(folder, workdir, steps, x0, y_r)`: link the bare-metal closed-loop image
    (the harness templates: startup code, vector table, fault handler, linker script, the
    main of targets.firmware), newlib with semihosting (rdimon) for printf/exit;
  - `run(elf)`: run an image in the emulator (QEMU, semihosting), `run_command` its command line.
A target differing only in facts (another -mcpu/-mfpu, QEMU machine) is one record in one
new module of cfgen/targets/ (see cortex_m4.py); one with another toolchain or emulator
subclasses Target and overrides the methods.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from cfgen.core import toolchain
from cfgen.core.templating import render_template, template_bytes
from cfgen.spec.folder import load_spec
from cfgen.targets import sizes, stepcost
from cfgen.targets.firmware import HARNESS, write_main
from cfgen.targets.trace import parse as parse_trace

WARNINGS = ("-Wall", "-Wextra", "-Werror")


@dataclass(frozen=True)
class Target:
    name: str                        # as `cfgen build --target` takes it: "cortex-m4"
    title: str                       # as the generated README names it: "Cortex-M4F"
    cpu_flags: tuple[str, ...]       # -mcpu, -mthumb, float ABI and FPU
    tool_prefix: str = "arm-none-eabi-"  # gcc, size, nm of the cross toolchain
    harness: str = HARNESS           # templates/<harness>/: main.c.j2, startup.S.j2, link.ld, fault.c
    qemu: str = "qemu-system-arm"
    qemu_machine: str | None = None  # None: no emulator for this target (sizes only)
    fpu: str = "single"              # "single", "double" or "none": what a double build costs
    clock_hz: float = stepcost.DEFAULT_CLOCK_HZ  # the clock the CPU load is stated for, by default

    def tool(self, kind: str) -> str:
        """The path of one tool of the cross toolchain ("gcc", "size", "nm")."""
        return toolchain.tool(self.tool_prefix + kind)

    @property
    def c_flags(self) -> list[str]:
        return ["-std=c99", *self.cpu_flags, "-O2", "-ffp-contract=off", *WARNINGS]

    @property
    def command(self) -> str:
        """The compiler and the flags that set the figures, as the generated README shows them."""
        return " ".join([f"{self.tool_prefix}gcc", *self.cpu_flags, "-O2"])

    def compiler_version(self) -> str:
        """The first line of the cross compiler's `--version`: every size figure is of this compiler."""
        return toolchain.version(self.tool_prefix + "gcc")

    def measure(self, folder: Path | str, workdir: Path | str) -> sizes.SizeReport:
        """Compile NAME.c and NAME_plant.c for the target and measure them.

        Flash is text + rodata of NAME.o; RAM is sizeof(NAME_state) (measured on
        the target ABI by compiling a one-line probe) plus NAME.o's data and bss;
        the stack of NAME_step comes from `-fcallgraph-info=su` (see sizes.worst_stack).
        """
        folder, workdir = Path(folder).resolve(), Path(workdir).resolve()
        workdir.mkdir(parents=True, exist_ok=True)
        spec = load_spec(folder)
        name = spec.name
        gcc, nm, size = self.tool("gcc"), self.tool("nm"), self.tool("size")
        flags = [*self.c_flags, "-fstack-usage", "-I", str(folder)]

        def compile_(src: Path, obj: Path, extra: tuple[str, ...] = ()) -> Path:
            toolchain.run([gcc, *flags, *extra, "-c", str(src), "-o", str(obj)], cwd=workdir)
            return obj

        ctl = compile_(folder / f"{name}.c", workdir / f"{name}.o", ("-fcallgraph-info=su",))
        plant = compile_(folder / f"{name}_plant.c", workdir / f"{name}_plant.o")
        probe_src = workdir / "cfgen_sizeof_state.c"
        probe_src.write_text(f'#include "{name}.h"\n{name}_state cfgen_sizeof_state;\n')
        probe = compile_(probe_src, workdir / "cfgen_sizeof_state.o")
        state = sizes.symbol_size(probe, "cfgen_sizeof_state", nm)
        sec, psec = sizes.section_sizes(ctl, size), sizes.section_sizes(plant, size)
        stack, chain, bounded, external = sizes.worst_stack((workdir / f"{name}.ci").read_text(), f"{name}_step")
        return sizes.SizeReport(
            name=name, real=spec.codegen.real,
            text=sec["text"], rodata=sec["rodata"], data=sec["data"], bss=sec["bss"],
            state=state, stack=stack, stack_path=chain, stack_bounded=bounded,
            external_calls=external, undefined=sizes.undefined_symbols(ctl, nm),
            plant_flash=psec["text"] + psec["rodata"], plant_undefined=sizes.undefined_symbols(plant, nm),
            compiler=self.compiler_version(), target=self.name, title=self.title, command=self.command)

    def _harness_file(self, name: str, workdir: Path) -> Path:
        """A harness file used as is (templates/<harness>/NAME), copied into workdir for the compiler."""
        path = workdir / name
        path.write_bytes(template_bytes(f"{self.harness}/{name}"))
        return path

    def build_firmware(self, folder: Path | str, workdir: Path | str, steps: int, x0: Sequence[float],
                       y_r: str | Sequence[str] | None, *, every: int = 1, substeps: int = 4,
                       measure_stack: bool = False, count_instructions: bool = False, enable_fpu: bool = True,
                       reference: str | None = None) -> Path:
        """Build the bare-metal closed-loop image of the folder; returns the ELF.

        The controller and plant are compiled with the flags of `measure`. measure_stack adds a
        stack high-water mark of NAME_step; count_instructions counts instructions per NAME_step
        with SysTick (run with icount=True). enable_fpu=False leaves the FPU off, for testing the
        fault path. y_r = None takes the reference from `reference` (see firmware.write_main)."""
        folder, workdir = Path(folder).resolve(), Path(workdir).resolve()
        workdir.mkdir(parents=True, exist_ok=True)
        if measure_stack and count_instructions:
            raise ValueError("measure_stack and count_instructions are separate runs")
        name = load_spec(folder).name
        link, fault = self._harness_file("link.ld", workdir), self._harness_file("fault.c", workdir)
        (workdir / "startup.S").write_text(render_template(f"{self.harness}/startup.S.j2", enable_fpu=enable_fpu))
        main = write_main(folder, workdir / "main.c", steps, x0, y_r, every=every, substeps=substeps,
                          measure_stack=measure_stack, count_instructions=count_instructions, harness=self.harness,
                          reference=reference)
        elf = workdir / f"{name}_qemu.elf"
        toolchain.run([self.tool("gcc"), *self.c_flags, "--specs=rdimon.specs", "-nostartfiles", "-T", str(link),
                       f"-Wl,-Map={workdir / (name + '_qemu.map')}", "-I", str(folder),
                       str(workdir / "startup.S"), str(fault), str(main),
                       str(folder / f"{name}.c"), str(folder / f"{name}_plant.c"), "-lm", "-o", str(elf)],
                      cwd=workdir)
        return elf

    def step_cost(self, folder: Path | str, workdir: Path | str, reference: str,
                  clock_hz: float | None = None) -> stepcost.StepCost | None:
        """Instructions of NAME_step over the first samples of the folder's closed loop (from the
        spec's initial state, its reference printed by cfgen: `reference` is the reference
        kernel's C text), counted on the emulator; None when the target has none."""
        if self.qemu_machine is None:
            return None
        spec = load_spec(folder)
        steps = stepcost.steps_for(spec.codegen.dt)
        elf = self.build_firmware(folder, workdir, steps, spec.initial.x, None, every=steps,
                                  count_instructions=True, reference=reference)
        run = parse_trace(self.run(elf, timeout=300, icount=True)[0])
        return stepcost.StepCost(real=spec.codegen.real, steps=steps, mean=run.extra["instructions_per_step"],
                                 worst=run.extra["instructions_worst_step"], refused=run.failures,
                                 dt=spec.codegen.dt, clock_hz=self.clock_hz if clock_hz is None else clock_hz)

    def run_command(self, elf: Path | str, icount: bool = False) -> list[str]:
        """The emulator command line for an image (semihosting on, no serial, no monitor)."""
        if self.qemu_machine is None:
            raise toolchain.ToolError(f"target {self.name} has no emulator")
        cmd = [toolchain.tool(self.qemu), "-M", self.qemu_machine, "-nographic", "-monitor", "none",
               "-serial", "none", "-semihosting-config", "enable=on,target=native"]
        if icount:
            cmd += ["-icount", "shift=0"]
        return cmd + ["-kernel", str(elf)]

    def run(self, elf: Path | str, timeout: float = 60, icount: bool = False) -> tuple[str, float]:
        """Run an image in the emulator; (output, wall-clock seconds), output being stdout then stderr.

        icount=True runs with -icount shift=0 (deterministic, SysTick counts instructions).
        A non-zero exit (fault, exit(rc != 0)) raises ToolError."""
        return toolchain.run_timed(self.run_command(elf, icount), timeout, "QEMU")
