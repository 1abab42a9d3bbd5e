"""The targets a generated controller is cross-built for: one module of this package each.

    from cfgen.targets import registry
    registry.names()           # ("cortex-m4",): what `cfgen build --target` accepts
    t = registry.get("cortex-m4")
    report = t.measure(folder, workdir)            # sizes.SizeReport
    elf = t.build_firmware(folder, workdir, steps, x0, "sinf(t)")
    trace.parse(t.run(elf)[0])                     # targets.trace.FirmwareTrace

A target is a module of this package with a module-level TARGET (a `base.Target`); the
registry (`registry`) finds every such module on first use (pkgutil over this package's
__path__), so a new target (Cortex-M7, M33) is one new file. `registry.register` adds one made
elsewhere. This file imports nothing, so that a module of the package (sizes, stepcost, trace)
costs its importer only what that module imports.
"""
