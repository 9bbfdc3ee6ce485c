"""Tables for the benchmark scripts: aligned plain text or Markdown."""

from __future__ import annotations

from collections.abc import Sequence


def format_table(
    header: Sequence[str], cells: Sequence[Sequence[str]], left: int, markdown: bool
) -> str:
    """An aligned plain-text table or a Markdown table; the first ``left`` columns are text."""
    numeric = [i >= left for i in range(len(header))]
    if markdown:
        rule = ["---:" if right else "---" for right in numeric]
        lines = [tuple(header), tuple(rule), *map(tuple, cells)]
        return "\n".join("| " + " | ".join(line) + " |" for line in lines)
    widths = [max(len(line[i]) for line in (header, *cells)) for i in range(len(header))]

    def join(line: Sequence[str]) -> str:
        return "  ".join(
            text.rjust(width) if right else text.ljust(width)
            for text, width, right in zip(line, widths, numeric, strict=True)
        ).rstrip()

    return "\n".join([join(header), join(["-" * w for w in widths]), *map(join, cells)])
