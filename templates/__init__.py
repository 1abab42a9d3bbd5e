"""cfgen's Jinja2 templates, installed as the package `cfgen.templates` (see pyproject.toml)."""
