"""Atomic text files."""
import os

from rl_core.files import write_text_atomic


def test_write_text_atomic_replaces_the_whole_file(tmp_path):
    path = str(tmp_path / 'layout.json')
    write_text_atomic(path, 'old')
    assert write_text_atomic(path, 'new\n') == path
    assert open(path, encoding='utf-8').read() == 'new\n'
    assert os.listdir(tmp_path) == ['layout.json']  # no temporary file left behind


def test_write_csv_writes_the_named_columns_of_each_row_atomically(tmp_path):
    import csv

    from rl_core.files import write_csv
    path = tmp_path / 'rows.csv'
    path.write_text('old')
    rows = [{'a': 1, 'b': 'x', 'ignored': 0}, {'a': 2, 'b': 'y'}]
    assert write_csv(str(path), iter(rows), ('a', 'b')) == str(path)
    with open(path, newline='') as f:
        assert list(csv.reader(f)) == [['a', 'b'], ['1', 'x'], ['2', 'y']]
    assert [p.name for p in tmp_path.iterdir()] == ['rows.csv']   # no temporary file left
