"""tools/count_instructions.py: the log's instructions per tick from callgrind's counts."""

from __future__ import annotations

import pytest

from tools import count_instructions as C

ANNOTATED = """\
--------------------------------------------------------------------------------
Ir
--------------------------------------------------------------------------------
5,493,168,218 (100.0%)  PROGRAM TOTALS

--------------------------------------------------------------------------------
Ir                    file:function
--------------------------------------------------------------------------------
590,399,212 (10.75%)  zstd.c:ZSTD_compressBlock_fast [/v/site-packages/zstandard/backend_c.so]
321,896,564 ( 5.86%)  /Python/ceval.c:_PyEval_EvalFrameDefault'2 [/lib/libpython3.11.so.1.0]
 79,425,308 ( 1.45%)  zstd.c:ZSTD_seqToCodes [/v/site-packages/zstandard/backend_c.so]
"""


def test_counts_read_the_totals_and_zstds_functions():
    assert C.counts(ANNOTATED) == (5_493_168_218, 590_399_212 + 79_425_308)
    with pytest.raises(ValueError, match="PROGRAM TOTALS"):
        C.counts("nothing here\n")


def test_per_tick_is_the_difference_over_the_extra_ticks():
    assert C.per_tick((1000, 100), (7000, 2500), 300) == (20.0, 8.0)


def test_it_refuses_a_missing_valgrind_and_a_folder_that_is_no_checkout(
    tmp_path, monkeypatch, capsys
):
    monkeypatch.setattr(C.shutil, "which", lambda tool: None)
    assert C.main([]) == 2
    assert "valgrind" in capsys.readouterr().err
    monkeypatch.setattr(C.shutil, "which", lambda tool: f"/usr/bin/{tool}")
    assert C.main(["--checkout", str(tmp_path)]) == 2
    assert "not a checkout of snakeform" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        C.main(["--reps", "1"])
    for bad, reason in (("{", "not JSON"), ("[1]", "not a JSON object")):
        with pytest.raises(SystemExit) as exit_:
            C.main(["--log-options", bad])
        assert exit_.value.code == 2 and f"--log-options: {reason}" in capsys.readouterr().err


def test_a_checkout_that_cannot_write_the_ticks_is_one_line_not_a_traceback(
    tmp_path, monkeypatch, capsys
):
    (tmp_path / "snakeform").mkdir()
    (tmp_path / "snakeform" / "__init__.py").write_text("")
    monkeypatch.setattr(C.shutil, "which", lambda tool: f"/usr/bin/{tool}")
    monkeypatch.setattr(C, "record", lambda followers, seconds, out: 100)

    def fails(checkout, ticks_file, reps, work, log_options):
        stderr = b"Traceback (most recent call last):\nAttributeError: no field 'hit'\n"
        raise C.subprocess.CalledProcessError(1, ["valgrind"], stderr=stderr)

    monkeypatch.setattr(C, "count", fails)
    assert C.main(["--checkout", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.strip() == f"count_instructions: {tmp_path}: AttributeError: no field 'hit'"
