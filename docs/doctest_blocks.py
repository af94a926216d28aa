"""A griffe extension of the attjax site: the docstrings' doctest runs (``>>>`` lines and their
output) become fenced ``pycon`` code blocks, so the API reference shows each runnable example as
code. The docstrings themselves stay plain doctests, run by the test suite."""

import griffe


def fence_doctests(text):
    """Wrap each run of lines from a ``>>>`` line to the next blank line in a ``pycon`` fence."""
    out, inside = [], False
    for line in text.splitlines():
        if not inside and line.lstrip().startswith(">>>"):
            out.append("```pycon")
            inside = True
        elif inside and not line.strip():
            out.append("```")
            inside = False
        out.append(line)
    if inside:
        out.append("```")
    return "\n".join(out)


class DoctestBlocks(griffe.Extension):
    def on_object(self, *, obj, **kwargs):
        if obj.docstring is not None:
            obj.docstring.value = fence_doctests(obj.docstring.value)
