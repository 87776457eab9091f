"""``founder-gym report RUN --html``: the Markdown report as one self-contained HTML page.

The page is :func:`founder_gym.eval.report.write_report`'s Markdown rendered to HTML, with
every picture it shows (PNG, GIF, JPEG) embedded as a ``data:`` URI, so that the one file
opens from anywhere, in any browser. Links to other files of the run (configs,
checkpoints) stay links, relative to the page.
"""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path

IMAGE_TYPES: dict[str, str] = {
    ".png": "image/png",
    ".gif": "image/gif",
    ".jpg": "image/jpeg",
    ".jpeg": "image/jpeg",
}
_IMG = re.compile(r'<img alt="([^"]*)" src="([^"]+)" ?/?>')
STYLE = """
body { font-family: system-ui, sans-serif; margin: 2rem; max-width: 72rem; color: #222; }
table { border-collapse: collapse; font-size: 0.9rem; margin: 0.5rem 0; }
td, th { border: 1px solid #ccc; padding: 0.2rem 0.6rem; }
img { max-width: 100%; image-rendering: pixelated; border: 1px solid #ddd; }
code { background: #f4f4f4; padding: 0 0.2rem; }
"""


def embed_images(body: str, base: Path) -> str:
    """``body`` with each ``<img src="path">`` (relative to ``base``) replaced by its
    ``data:`` URI; a missing picture becomes a visible note."""

    def inline(match: re.Match[str]) -> str:
        alt, src = match.group(1), html.unescape(match.group(2))
        if src.startswith(("data:", "http://", "https://")):
            return match.group(0)
        path = (base / src).resolve()
        kind = IMAGE_TYPES.get(path.suffix.lower())
        if kind is None or not path.is_file():
            return f'<em class="missing">[{alt}: {html.escape(src)} is missing]</em>'
        data = base64.b64encode(path.read_bytes()).decode("ascii")
        return f'<img alt="{alt}" src="data:{kind};base64,{data}">'

    return _IMG.sub(inline, body)


def markdown_to_html(markdown_text: str, base: str | Path, title: str) -> str:
    """A whole HTML page of ``markdown_text`` whose relative paths start at ``base``."""
    import markdown

    body = markdown.markdown(markdown_text, extensions=["tables", "fenced_code"])
    return (
        '<!doctype html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f"<title>{html.escape(title)}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n"
        f"{embed_images(body, Path(base))}\n</body>\n</html>\n"
    )


def write_html_report(markdown_file: str | Path, out: str | Path | None = None) -> Path:
    """Render the report ``markdown_file`` to ``out`` (default: beside it, ``.html``)."""
    markdown_file = Path(markdown_file)
    out = Path(out) if out is not None else markdown_file.with_suffix(".html")
    if out.resolve().parent != markdown_file.resolve().parent:
        raise ValueError(
            f"the HTML report {out} must sit beside its Markdown {markdown_file} (its links "
            "to the run's files are relative to that folder)"
        )
    page = markdown_to_html(markdown_file.read_text(), markdown_file.parent, markdown_file.stem)
    tmp = out.with_name(f".{out.name}.tmp")
    tmp.write_text(page)
    tmp.replace(out)
    return out
