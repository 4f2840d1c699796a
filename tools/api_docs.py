"""Write docs/api.md, the reference of the wire_sim API, from its numpy-style docstrings.

    python tools/api_docs.py            # write docs/api.md
    python tools/api_docs.py --check    # exit 1 if docs/api.md is not what the docstrings give
"""

import argparse
import inspect
from pathlib import Path
import re
import sys

import wire_sim

OUT = Path(__file__).resolve().parents[1] / "docs" / "api.md"
SECTION = re.compile(r"^(Parameters|Returns|Raises|Attributes|Examples|Notes)\n-+$", re.MULTILINE)


def markdown_docstring(text: str) -> str:
    """numpy-style sections as markdown: a section's ``name : type`` lines become list items with
    their indented description, a doctest a code block."""
    out, section = [], None
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if i + 1 < len(lines) and SECTION.match(f"{line}\n{lines[i + 1]}"):
            section = line
            out += ["", f"**{line}**", ""]
            i += 2
            continue
        if line.startswith(">>>"):
            block = []
            while i < len(lines) and lines[i].strip():
                block.append(lines[i])
                i += 1
            out += ["```python", *block, "```"]
            continue
        if section and line and not line.startswith(" "):
            name, _, kind = line.partition(" : ")
            out.append(f"- `{name}`" + (f" ({kind})" if kind else ""))
        elif section and line.startswith("    "):
            out.append(f"  {line.strip()}")
        else:
            out.append(line)
        i += 1
    return re.sub(r"\n{3,}", "\n\n", "\n".join(out)).strip() + "\n"


def entry(name: str, item) -> list[str]:
    if inspect.isclass(item):
        lines = [f"## class `{name}`", "", markdown_docstring(inspect.getdoc(item) or "")]
        for member, value in vars(item).items():
            if member.startswith("_"):
                continue
            if isinstance(value, property):
                lines += [f"### `{name}.{member}` (property)", "", markdown_docstring(inspect.getdoc(value) or "")]
            elif inspect.isfunction(value):
                signature = str(inspect.signature(value)).replace("(self, ", "(").replace("(self)", "()")
                lines += [f"### `{name}.{member}{signature}`", "", markdown_docstring(inspect.getdoc(value) or "")]
        return lines
    return [f"## `{name}{inspect.signature(item)}`", "", markdown_docstring(inspect.getdoc(item) or "")]


def document() -> str:
    lines = ["# wire_sim: the Python API", "",
             "Generated from the docstrings by `python tools/api_docs.py`; do not edit by hand "
             "(`tests/test_api.py` checks it is current). Examples: `examples/`.", "",
             markdown_docstring(inspect.getdoc(wire_sim))]
    for name in wire_sim.__all__:
        item = getattr(wire_sim, name)
        if name == "ConfigError":
            lines += [f"## `{name}`", "", "The one-line error of bad input (`wire_core.validation.ConfigError`): "
                      "the message names the file, field or argument and the reason.", ""]
            continue
        lines += entry(name, item)
    return "\n".join(lines).rstrip() + "\n"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="compare with docs/api.md instead of writing it")
    args = parser.parse_args()
    text = document()
    if args.check:
        if not OUT.is_file() or OUT.read_text() != text:
            print(f"{OUT} is stale: run python tools/api_docs.py", file=sys.stderr)
            return 1
        return 0
    OUT.write_text(text)
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
