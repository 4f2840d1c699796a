"""The fenced code blocks of README.md and docs/*.md: the shell ones run as written
(``tests/test_docs_blocks.py``), unless their info string says ``not-run: WHY``."""

from dataclasses import dataclass
from pathlib import Path
import re

REPO = Path(__file__).resolve().parent.parent
PAGES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
SHELL = {"bash", "sh", "shell"}
FENCE = re.compile(r"^```(.*)$")


@dataclass
class Block:
    page: Path
    line: int         # of the opening fence, 1-based
    language: str     # the info string's first word ("" for none)
    not_run: str      # the reason after "not-run:", "" for a block that runs
    text: str

    def __str__(self) -> str:
        return f"{self.page.relative_to(REPO)}:{self.line}"

    def commands(self) -> list[list[str]]:
        """The block's commands as words (continued lines joined, comments and blank lines left out)."""
        joined = self.text.replace("\\\n", " ")
        return [line.split("#", 1)[0].split() for line in joined.splitlines()
                if line.split("#", 1)[0].strip()]


def blocks(page: Path) -> list[Block]:
    found, opened, lines = [], None, []
    for number, line in enumerate(page.read_text(encoding="utf-8").splitlines(), 1):
        fence = FENCE.match(line)
        if fence and opened is None:
            opened, lines = (number, fence.group(1).strip()), []
        elif fence:
            info = opened[1]
            language = info.split()[0] if info else ""
            reason = info.split("not-run:", 1)[1].strip() if "not-run:" in info else ""
            found.append(Block(page, opened[0], language, reason, "\n".join(lines) + "\n"))
            opened = None
        elif opened is not None:
            lines.append(line)
    assert opened is None, f"{page}:{opened[0]}: a block is never closed"
    return found


def shell_blocks(page: Path) -> list[Block]:
    return [block for block in blocks(page) if block.language in SHELL]
