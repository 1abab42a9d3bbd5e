"""The Jinja2 template environment: one per process, over the package cfgen.templates.

The templates are templates/ in the source tree and cfgen/templates/ in a wheel, read through
importlib (installed or editable). StrictUndefined: a missing value is an error, never an empty
string. Every free-text value goes through one of the filters c_comment, c_string, markdown
(cfgen.text). Used by render (the generated folder), binding (its shim), harness (the host
closed loop) and the targets (firmware harness).
"""

from __future__ import annotations

import functools
from importlib import resources

import jinja2

from . import text

TEMPLATE_PACKAGE = "cfgen.templates"  # templates/ in the source tree, cfgen/templates/ when installed
FILTERS = {"c_comment": text.c_comment, "c_string": text.c_string, "markdown": text.markdown,
           "macro": text.macro_prefix}  # {{ name|macro }}_N: the C macros' upper-case prefix


def template_bytes(name: str) -> bytes:
    """A file of the templates package that is used as is (e.g. cortex_m/link.ld)."""
    return resources.files(TEMPLATE_PACKAGE).joinpath(*name.split("/")).read_bytes()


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
    )
    env.filters.update(FILTERS)
    return env


def render_template(template: str, **params: object) -> str:
    """Render one template of the package with `params`."""
    return environment().get_template(template).render(**params)
