"""``icetank count`` (icetank/count.py): the arithmetic on callgrind's dumps, the command's
checks, and (slow, where valgrind and a C compiler are installed) one counted run."""

import json
import shutil

import pytest

from icetank.cli import main
from icetank.count import (EVENTS, LINE_BYTES, SAME_SCENE_REL, CountError, parse_totals,
                           per_floe_step)

DUMP = """# callgrind format
version: 1
creator: callgrind-3.19.0
events: Ir Dr Dw I1mr D1mr D1mw ILmr DLmr DLmw
summary: 0
fn=(1) kernel
0 5 1
totals: 12000 4000 2000 10 300 60 1 24 16
"""


def test_totals_are_read_by_the_events_line_and_trailing_zeros_restored(tmp_path):
    p = tmp_path / "cg.1"
    p.write_text(DUMP)
    t = parse_totals(str(p))
    assert t == dict(zip(EVENTS, (12000, 4000, 2000, 10, 300, 60, 1, 24, 16)))
    # callgrind leaves trailing zero events out of a totals line: they are zeros, not lost
    p.write_text(DUMP.replace("totals: 12000 4000 2000 10 300 60 1 24 16", "totals: 7 3"))
    t = parse_totals(str(p))
    assert (t["Ir"], t["Dr"], t["DLmw"]) == (7, 3, 0)


def test_a_file_that_is_no_dump_is_named_in_the_error(tmp_path):
    p = tmp_path / "not-a-dump.txt"
    p.write_text("hello\n")
    with pytest.raises(CountError, match="not-a-dump.txt"):
        parse_totals(str(p))


def test_per_floe_step_divides_by_floes_times_steps_and_counts_lines_as_bytes():
    t = dict(zip(EVENTS, (12000, 4000, 2000, 10, 300, 60, 1, 24, 16)))
    p = per_floe_step(t, floes=100, steps=3)
    assert p["Ir"] == pytest.approx(40.0)
    assert p["D1mr"] == pytest.approx(1.0)
    # 40 lines read or written from memory over 300 floe-steps, 64 B each
    assert p["bytes_from_memory"] == pytest.approx(40 / 300 * LINE_BYTES)


@pytest.mark.parametrize("args, key", [
    (["--floes", "1000", "--steps", "0"], "--steps"),
    (["--floes", "1000", "--ll-mb", "24"], "--ll-mb"),
    (["--floes", "1000", "--stir", "0", "--equal-work"], "--equal-work"),
    (["--floes", "5"], "--floes"),
])
def test_bad_options_are_refused_by_name_before_anything_runs(args, key, capsys):
    assert main(["count", *args]) == 2
    assert key in capsys.readouterr().err


def test_missing_valgrind_is_a_clear_error(monkeypatch):
    import icetank.count as c

    monkeypatch.setattr(c.shutil, "which", lambda name: None)
    with pytest.raises(CountError, match="valgrind"):
        c.run_counts([1000])


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("valgrind") is None or shutil.which("cc") is None,
                    reason="needs valgrind and a C compiler")
def test_a_count_is_the_bench_scene_and_repeats(tmp_path):
    """The same size counted twice in one command: the counts are of the step's inputs, so
    the two agree within 1 % (the rest is the Python around the launch, whose dictionaries
    are hashed differently in each process: about 0.3 % at 1 000 floes), and the growth
    from the first to the second is 1 within that. The counted run is the native run's
    scene (SAME_SCENE_REL), most data reads hit the first level, and a last-level miss is a
    first-level miss."""
    from icetank.count import _build_helper, run_counts

    try:  # valgrind without its client-request header (valgrind/callgrind.h): nothing to test
        _build_helper(shutil.which("cc"), str(tmp_path))
    except CountError as e:
        pytest.skip(str(e))
    out = run_counts([1000, 1000], steps=2, settle_s=0.3, keep_dir=str(tmp_path))
    a, b = out["counts"]
    for r in (a, b):
        assert r["same_scene"]
        assert abs(r["contacts_per_floe"] / r["native_contacts_per_floe"] - 1) <= SAME_SCENE_REL
        p = r["per_floe_step"]
        assert p["Ir"] > 1000  # a step of the 1 000-floe field is thousands per floe
        assert 0 < p["D1mr"] < 0.2 * p["Dr"]
        assert p["DLmr"] <= p["D1mr"]
    assert out["growth"]["Ir"] == pytest.approx(1.0, abs=0.01)
    assert b["totals"]["D1mr"] == pytest.approx(a["totals"]["D1mr"], rel=0.02)
    assert len(list(tmp_path.glob("callgrind.*.1000.*.1"))) == 2  # both dumps kept
    json.dumps(out)  # the summary the command prints with --json
