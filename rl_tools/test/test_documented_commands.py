"""Every `scripts/ros2` command the README and docs/ show is one the tools take as written:
each verb's flags parse (an unknown one would be refused with exit code 2), and each
`run PKG EXE` names an installed executable. What the commands print against a live graph is
the graph tests' part (tests/test_topic_tool.py, test_graph_daemon.py, test_managed_nodes.py)."""
from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from rl_runtime.launching import resolve_executable
from rl_tools import lifecycle, node, param, service, topic

ROOT = Path(__file__).resolve().parents[2]
PAGES = [ROOT / 'README.md', *sorted((ROOT / 'docs').glob('*.md'))]
TOOLS = {'topic': topic, 'node': node, 'param': param, 'service': service,
         'lifecycle': lifecycle}
# Shown as refused, on purpose: the example of a flag the tools do not take.
REFUSED = {'topic echo --include-message-info /lab1/state'}
COMMAND = re.compile(r'scripts/ros2 ((?:run|topic|node|param|service|lifecycle) [^`\n|>#]*)')
PLACEHOLDER = re.compile(r'\b[A-Z]{3,}\b|\.\.\.|\[|\\')


def documented_commands() -> list[tuple[str, str]]:
    """(page, command after `scripts/ros2`) for each command shown, fenced or inline (an
    inline one may run over a line break), but the forms with placeholders (`NODE`, `...`)."""
    found = []
    for page in PAGES:
        text = page.read_text(encoding='utf-8')
        fenced = re.findall(r'```[^\n]*\n(.*?)```', text, re.DOTALL)
        inline = [span.replace('\n', ' ') for span in
                  re.findall(r'(?<!`)`([^`]+)`(?!`)', re.sub(r'```.*?```', '', text,
                                                           flags=re.DOTALL))]
        for chunk in [*fenced, *inline]:
            for line in chunk.splitlines() or [chunk]:
                for command in COMMAND.findall(line):
                    command = command.strip()
                    # (a verb alone, `scripts/ros2 param set`, is a mention, not a command)
                    if command.split()[2:] and not PLACEHOLDER.search(command):
                        found.append((page.name, command))
    return sorted(set(found))


COMMANDS = documented_commands()


def test_the_pages_show_commands_of_every_verb():
    verbs = {command.split()[0] for _, command in COMMANDS}
    assert {'run', 'topic', 'param', 'service', 'lifecycle'} <= verbs, verbs


@pytest.mark.parametrize('page,command', COMMANDS, ids=[f'{p}: {c}' for p, c in COMMANDS])
def test_a_documented_command_is_taken_as_written(page, command, capsys):
    tool, *argv = shlex.split(command)
    if tool == 'run':
        package, executable = argv[:2]
        assert Path(resolve_executable(package, executable)).is_file()
        return
    if command in REFUSED:
        with pytest.raises(SystemExit) as refused:
            TOOLS[tool].parse_args(argv)
        assert refused.value.code == 2
        return
    try:
        TOOLS[tool].parse_args(argv)
    except SystemExit as exc:
        pytest.fail(f'{page}: scripts/ros2 {command}: exit {exc.code}: '
                    f'{capsys.readouterr().err}')
