"""The examples whose generated C is committed under generated/, and how each is built.

`python -m cfgen.app.shipped` regenerates them all; a test checks that generated/ equals a
fresh regeneration byte for byte.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

from cfgen import family, generate
from cfgen.core import output, text
from cfgen.spec import schema as specmod
from cfgen.targets import registry

ROOT = Path(__file__).resolve().parents[2]  # the checkout: cfgen/app/shipped.py

# folder name under generated/ -> where its spec comes from
SHIPPED: dict[str, str] = {
    "paper": "examples/paper.toml",
    "paper_float": "examples/paper.toml:float",
    "varying_gain": "examples/varying_gain.toml",
    "arm": "examples/arm.toml",
    "compressor": "examples/compressor.toml",
    "order1": "order:1",
    "order3": "order:3",
    "order5": "order:5",
}


def spec_of(source: str, root: Path = ROOT) -> specmod.Spec:
    if source.startswith("order:"):
        return family.spec(int(source.split(":")[1]))
    path, _, real = source.partition(":")
    sp = specmod.load(root / path)
    if real:
        sp = sp.renamed(f"{sp.name}_{real}").with_codegen(real=real)
    return sp


def regenerate(out: Path, root: Path = ROOT, discard: bool = False) -> list[Path]:
    """Build every shipped folder into out/; discard: first delete a folder there that cfgen would
    refuse (for generated/ itself, whose every file git keeps, e.g. after a merge)."""
    written = []
    specs = {folder: spec_of(source, root) for folder, source in SHIPPED.items()}
    for folder, sp in specs.items():  # shipped together: no two names equal once upper-cased
        text.check_macro_name(sp.name, f"{SHIPPED[folder]}: name", tuple(s.name for s in specs.values()))
    for folder in SHIPPED:
        path = Path(out) / folder
        if discard and path.is_dir() and not path.is_symlink() and output.inspect(path)[0] == "foreign":
            shutil.rmtree(path)
        _, files = generate.build(specs[folder], path, target=registry.DEFAULT)
        written += files.files
    return written


if __name__ == "__main__":
    for f in regenerate(ROOT / "generated", discard=True):
        print(f"wrote {f.relative_to(ROOT)}")
    sys.exit(0)
