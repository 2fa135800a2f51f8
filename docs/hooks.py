"""mkdocs hook: the docstrings' cross-reference roles (``:func:`design```, ``:class:`~.run.RunReport```) shown as
code on the API pages, as they read in the source."""

import re

from markdown import Extension
from markdown.preprocessors import Preprocessor

#: A role and its target; a leading ``~`` or ``.`` (Sphinx's short and relative forms) is dropped.
ROLE = re.compile(r":(?:func|class|meth|mod|attr|data|exc):`~?\.?([^`]+)`")


class _Roles(Preprocessor):
    def run(self, lines):
        return [ROLE.sub(r"`\1`", line) for line in lines]


class RolesExtension(Extension):
    """Python-Markdown extension: each role becomes inline code of its target."""

    def extendMarkdown(self, md):
        md.preprocessors.register(_Roles(md), "docstring_roles", 27)


def on_config(config):
    config.markdown_extensions.append(RolesExtension())
    return config
