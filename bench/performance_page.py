"""docs/performance.md, the page ``make bench`` writes: ``bench/lockstep.py`` starts it anew
with its table, and each later benchmark of the same ``make bench`` adds its own table as a
section (replacing that section if it is there already). Never edited by hand."""
from __future__ import annotations

import os

PAGE = os.path.join('docs', 'performance.md')


def add_section(title: str, table: str, path: str = PAGE) -> None:
    """The page with ``## title`` holding ``table`` (a printed table, kept as is)."""
    text = open(path, encoding='utf-8').read() if os.path.exists(path) else '# Performance\n'
    heading = f'\n## {title}\n'
    if heading in text:
        start = text.index(heading)
        after = text.find('\n## ', start + len(heading))
        text = text[:start] + (text[after:] if after >= 0 else '\n')
    text = text.rstrip('\n') + '\n' + heading + f'\n```\n{table.rstrip()}\n```\n'
    with open(path + '.tmp', 'w', encoding='utf-8') as f:
        f.write(text)
    os.replace(path + '.tmp', path)
