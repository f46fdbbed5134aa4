"""appell.tables: one bounded reader for every user table, every error located."""
from __future__ import annotations

import os
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from appell import tables
from appell.errors import AppellError
from appell.tables import check_increasing, read_table


def _file(tmp_path, content, name="t.csv"):
    path = tmp_path / name
    (path.write_bytes if isinstance(content, bytes) else path.write_text)(content)
    return path


def test_reads_the_named_columns_in_their_order_and_skips_the_rest(tmp_path):
    path = _file(tmp_path, " y , note, t \n\n2, a ,0\n 3,b, 1.5\n")
    table = read_table(path, ["t", "y"])
    assert table.columns == ("t", "y") and table.header == ("y", "note", "t")
    np.testing.assert_array_equal(table.data, [[0, 2], [1.5, 3]])
    assert table.lines == (3, 4)


@pytest.mark.parametrize("content, message", [
    (b"t,M1\n0,1\n1,\xff\n", "line 3, column 3: not UTF-8"),
    ("t,M1\n0,1\n1,nan\n", "line 3, column 'M1': 'nan' is not a finite number"),
    ("t,M1\n0,1\n1,-inf\n", "line 3, column 'M1'"),
    ("t,M1\n0,1\n1,1e999\n", "line 3, column 'M1'"),
    ("t,M1\n0,1\n1," + "9" * 400 + "\n", "line 3, column 'M1'"),
    ("t,M1\n0,1\n1,one\n", "line 3, column 'M1': 'one' is not a number"),
    ("t,M1\n0,1\n1\n", "line 3: column 'M1' is missing"),
    ("t,M2\n0,1\n", "line 1 (header): missing column(s) M1"),
    ("t,M1,M1\n0,1,1\n", "column 'M1' appears twice"),
    ("", "empty file"),
    ("t,M1\n", "0 data row(s)"),
    ("t,M1\n0,\x001\n", "line 2: a NUL character"),
])
def test_bad_tables_name_the_file_line_and_column(tmp_path, content, message):
    path = _file(tmp_path, content, "torques_7.csv")
    with pytest.raises(AppellError) as exc:
        read_table(path, ["t", "M1"])
    assert "torques_7.csv" in str(exc.value) and message in str(exc.value)


def test_special_and_huge_files_are_not_opened(tmp_path, monkeypatch):
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)                       # opening it would block forever
    with pytest.raises(AppellError, match="FIFO"):
        read_table(fifo, ["t"])
    with pytest.raises(AppellError, match="directory"):
        read_table(tmp_path, ["t"])
    big = tmp_path / "big.csv"
    with open(big, "wb") as f:
        f.truncate(tables.MAX_BYTES + 1)
    with pytest.raises(AppellError, match="more than the limit"):
        read_table(big, ["t"])
    monkeypatch.setattr(tables, "MAX_ROWS", 3)
    with pytest.raises(AppellError, match="more than the limit of 3 rows"):
        read_table(_file(tmp_path, "t\n" + "1\n" * 10), ["t"])


def test_time_must_increase_strictly(tmp_path):
    table = read_table(_file(tmp_path, "t\n0\n1\n1\n"), ["t"])
    with pytest.raises(AppellError, match="line 4: column 't': 1 does not increase"):
        check_increasing(table)


@settings(deadline=None, max_examples=150, suppress_health_check=[HealthCheck.too_slow,
                                                                   HealthCheck.function_scoped_fixture])
@example('"0\n0')          # a quoted header name holding a newline (found by Hypothesis)
@given(st.binary(max_size=300) | st.text(alphabet="t,M1 \n0123456789.e-+naif\"\x00", max_size=300))
def test_any_bytes_give_a_table_or_one_clear_error(tmp_path, content):
    path = _file(tmp_path, content)
    try:
        table = read_table(path, ["t", "M1"])
    except AppellError as exc:
        assert str(path) in str(exc) and "\n" not in str(exc)
    else:
        assert table.data.shape[1] == 2 and np.all(np.isfinite(table.data))


@pytest.mark.parametrize("content, message", [
    ("t,M1\n0,1_0\n", "'1_0' is not a number"),
    ("t,M1\n0,\uff11\n", "is not a number"),                       # a full-width digit
    ("t,M1\n0,1\n" + "," * (tables.MAX_LINE + 1) + "\n", "line 3: 65538 characters"),
    ("t,M1\n\x0c\n0,x\n", "line 3, column 'M1'"),                   # \x0c does not end a line
    ("t,M1\n0,1\r1,x\r", "line 3, column 'M1'"),                     # \r does
])
def test_numbers_are_ascii_and_lines_are_bounded_and_counted_right(tmp_path, content, message):
    with pytest.raises(AppellError, match=re.escape(message)):
        read_table(_file(tmp_path, content), ["t", "M1"])


def test_a_byte_order_mark_is_not_part_of_the_first_name(tmp_path):
    table = read_table(_file(tmp_path, "\ufefft,M1\n0,1\n".encode("utf-8")), ["t", "M1"])
    assert table.header == ("t", "M1")
