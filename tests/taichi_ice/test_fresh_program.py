"""A tank of a new field-shape class starts a fresh Taichi program when that loses nothing
(``taichi_ice.tank.FRESH_PROGRAM_FOR_NEW_SHAPES``), so that its fields are numbered as in a
fresh process. Taichi's kernel cache key holds the numbers (``SNode`` ids and the field tree's
id) of the fields a kernel reads; numbered otherwise, the tank's kernels are compiled again
although a fresh process compiled them before (the twenty-seventh round's 18-minute
recompile in ``icetank bench --sweep``).

A fresh process each: the restart frees every field of the program, and this process holds
the suite's tanks. Only the constructors run (small kernels), no step.
"""

import json
import os
import subprocess
import sys

import pytest

_SCRIPT = r"""
import json, sys
from types import SimpleNamespace
import numpy as np
import taichi as ti
import taichi_ice
from taichi_ice import runtime
from taichi_ice import tank as T
from taichi_ice.params import TankParams

T.FRESH_PROGRAM_FOR_NEW_SHAPES = sys.argv[1] == "on"
taichi_ice.init("cpu", "f64")
h = 0.25
sq = np.array([[-h, -h], [h, -h], [h, h], [-h, h]])
field = SimpleNamespace(vertices=np.stack([sq, sq]), n_vertices=np.array([4, 4], np.int32),
                        position_t=np.array([[3.0, -2.0], [5.0, -2.5]]), angle=np.zeros(2),
                        thickness=0.03)
# three shape classes: the grid's cell count falls in other buckets (16 384, 65 536, 131 072)
SMALL, BIG, HUGE = TankParams(14.0, 5.0), TankParams(200.0, 100.0), TankParams(400.0, 100.0)


def numbers(t):
    f = (t.m.mass, t.m.verts, t.s.x, t.s.cn)
    return [[x.snode.ptr.id for x in f], f[0].snode.ptr.get_snode_tree_id()]


out = {}
a = T.IceTank(field, None, tank=SMALL)
out["small_first"] = numbers(a)
out["key_small"] = list(a._pool_key[1:])
a.close()
del a
b = T.IceTank(field, None, tank=BIG)
out["big_after_small"] = numbers(b)
out["key_big"] = list(b._pool_key[1:])
out["restarts_1"] = T._LIVE["restarts"]
c = ti.lang.impl.current_cfg()
out["cfg"] = [str(c.default_fp), c.fast_math, c.advanced_optimization,
              c.offline_cache, c.offline_cache_max_size_of_files]
pos_b = b.snapshot()["position_t"]
# a live tank: no restart for a third class, and the live tank stays valid
c = T.IceTank(field, None, tank=SMALL)
out["small_while_big_alive"] = numbers(c)
out["big_still_valid"] = bool(np.array_equal(b.snapshot()["position_t"], pos_b))
out["restarts_2"] = T._LIVE["restarts"]
c.close()
b.close()
del b, c
# another field of the program (not the pool's): no restart, and that field keeps its value
x = ti.field(float, shape=3)
x[1] = 7.5
d = T.IceTank(field, None, tank=HUGE)
out["huge_with_foreign_field"] = numbers(d)
out["foreign_value"] = float(x[1])
out["restarts_3"] = T._LIVE["restarts"]
print("RESULT" + json.dumps(out))
"""


def _run(mode: str) -> dict:
    env = dict(os.environ)
    env.setdefault("ICETANK_KERNEL_OPT", "fast")
    r = subprocess.run([sys.executable, "-c", _SCRIPT, mode], env=env, capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    line = [s for s in r.stdout.splitlines() if s.startswith("RESULT")][-1]
    return json.loads(line[len("RESULT"):])


@pytest.fixture(scope="module")
def runs():
    return {mode: _run(mode) for mode in ("on", "off")}


def test_the_shape_classes_differ(runs):
    """The three tanks need fields of different shapes (else no restart is asked for)."""
    k = runs["on"]
    assert k["key_small"] != k["key_big"]


def test_a_new_shape_after_a_closed_tank_is_numbered_as_in_a_fresh_program(runs):
    on, off = runs["on"], runs["off"]
    # the first tank of a process is numbered as in a fresh program (by definition); the
    # second class, built after it was closed, gets the same numbers and tree
    assert on["big_after_small"] == on["small_first"]
    assert on["restarts_1"] == 1
    # without the restart the numbers follow on from the first tank's (what the cache missed)
    assert off["big_after_small"] != off["small_first"]
    assert min(off["big_after_small"][0]) > max(off["small_first"][0])
    assert off["restarts_1"] == 0


def test_the_fresh_program_keeps_the_settings_of_init(runs):
    """f64, ``fast_math`` off (the bit-for-bit agreement of the kernels rests on it), the
    kernel mode, and the raised cache limit survive the restart."""
    from taichi_ice.runtime import KERNEL_CACHE_BYTES

    fp, fast_math, adv, cache, limit = runs["on"]["cfg"]
    assert fp == "f64" and fast_math is False and cache is True
    assert adv == (os.environ.get("ICETANK_KERNEL_OPT", "fast") == "full")
    if not os.environ.get("TI_OFFLINE_CACHE_MAX_SIZE_OF_FILES", "").strip():
        assert limit == KERNEL_CACHE_BYTES


def test_no_restart_while_a_tank_is_alive(runs):
    on = runs["on"]
    assert on["restarts_2"] == on["restarts_1"]
    assert on["big_still_valid"]
    assert on["small_while_big_alive"] != on["small_first"]


def test_no_restart_while_another_field_exists(runs):
    on = runs["on"]
    assert on["restarts_3"] == on["restarts_2"]
    assert on["foreign_value"] == 7.5
    assert on["huge_with_foreign_field"] != on["small_first"]
