"""The Jinja2 template environment: one per process, over the package cfgen.templates.

The templates are templates/ in the source tree and cfgen/templates/ in a wheel, read through
importlib (installed or editable). StrictUndefined: a missing value is an error, never an empty
string. Every free-text value goes through one of the filters c_comment, c_string, markdown
(cfgen.core.text). The compiled templates are kept in Jinja's bytecode cache (a private folder under the
temporary directory, keyed by the template's source checksum and the Python version), so a command
does not recompile them each time: about a tenth of a `cfgen build`. A cache that cannot be written
is skipped, never an error. Used by render (the generated folder), binding (its shim), harness (the host
closed loop) and the targets (firmware harness).
"""

from __future__ import annotations

import functools
from importlib import resources

import jinja2
from jinja2 import bccache

from cfgen.core import text

TEMPLATE_PACKAGE = "cfgen.templates"  # templates/ in the source tree, cfgen/templates/ when installed
FILTERS = {"c_comment": text.c_comment, "c_string": text.c_string, "markdown": text.markdown,
           "macro": text.macro_prefix}  # {{ name|macro }}_N: the C macros' upper-case prefix


def template_bytes(name: str) -> bytes:
    """A file of the templates package that is used as is (e.g. cortex_m/link.ld)."""
    return resources.files(TEMPLATE_PACKAGE).joinpath(*name.split("/")).read_bytes()


class _BytecodeCache(bccache.FileSystemBytecodeCache):
    """Jinja's file cache of compiled templates; a cache it cannot read or write is skipped."""

    def load_bytecode(self, bucket: bccache.Bucket) -> None:
        try:
            super().load_bytecode(bucket)
        except (OSError, EOFError, ValueError):  # unreadable or truncated: compile the template
            bucket.reset()

    def dump_bytecode(self, bucket: bccache.Bucket) -> None:
        try:
            super().dump_bytecode(bucket)
        except OSError:
            pass


def _bytecode_cache() -> bccache.BytecodeCache | None:
    try:
        return _BytecodeCache(pattern="cfgen-%s.cache")
    except (OSError, RuntimeError):  # no usable private folder under the temporary directory
        return None


@functools.lru_cache(maxsize=1)
def environment() -> jinja2.Environment:
    """One environment per process, so its templates are compiled once; filters c_comment, c_string and
    markdown: every free-text value goes through one."""
    env = jinja2.Environment(
        loader=jinja2.PackageLoader(TEMPLATE_PACKAGE, ""),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        trim_blocks=True,
        lstrip_blocks=True,
        autoescape=False,
        bytecode_cache=_bytecode_cache(),
    )
    env.filters.update(FILTERS)
    return env


def render_template(template: str, **params: object) -> str:
    """Render one template of the package with `params`."""
    return environment().get_template(template).render(**params)
