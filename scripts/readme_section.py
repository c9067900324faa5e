"""The README's generated sections: the text between two markers, replaced by a script's output."""

from pathlib import Path


def replace_section(readme: Path, begin: str, end: str, body: str) -> None:
    """Write ``body`` between the markers ``begin`` and ``end`` of ``readme`` (both kept)."""
    text = Path(readme).read_text()
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    Path(readme).write_text(head + begin + "\n" + body + "\n" + end + tail)
