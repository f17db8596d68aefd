"""Atomic text files."""
import os

from rl_core.files import write_text_atomic


def test_write_text_atomic_replaces_the_whole_file(tmp_path):
    path = str(tmp_path / 'layout.json')
    write_text_atomic(path, 'old')
    assert write_text_atomic(path, 'new\n') == path
    assert open(path, encoding='utf-8').read() == 'new\n'
    assert os.listdir(tmp_path) == ['layout.json']  # no temporary file left behind
