"""API contracts: parameter validation, divergence detection, snapshots, step count."""

import numpy as np
import pytest

import taichi_ice
from taichi_ice import (
    Friction,
    IceParams,
    IceTank,
    SolverDivergedError,
    SolverParams,
    TankParams,
    VesselParams,
    WaterParams,
)

from .conftest import hand_field, square


@pytest.mark.parametrize("make, name", [
    (lambda: TankParams(-1.0, 5.0), "tank.length"),
    (lambda: IceParams(poisson_ratio=0.7), "ice.poisson_ratio"),
    (lambda: IceParams(restitution=1.5), "ice.restitution"),
    (lambda: Friction(0.1, 0.2), "friction.dynamic"),
    (lambda: WaterParams(current=(1.0, 2.0, 3.0)), "water.current"),
    (lambda: VesselParams(mass=(1.0, -2.0, 3.0)), "vessel.mass[1]"),
    (lambda: SolverParams(dt=0.5), "solver.dt"),
    (lambda: SolverParams(iterations=2.5), "solver.iterations"),
    (lambda: SolverParams(cpu_pipeline="yes"), "solver.cpu_pipeline"),
    (lambda: SolverParams(cpu_pipeline_auto=1), "solver.cpu_pipeline_auto"),
])
def test_bad_parameters_name_the_field(make, name):
    with pytest.raises(ValueError, match=name.replace("[", r"\[").replace("]", r"\]")):
        make()


def _tri(v):
    """A triangle padded to 8 vertex rows (last vertex repeated)."""
    v = np.asarray(v, float)
    return np.vstack([v, np.repeat(v[-1:], 5, axis=0)])


@pytest.mark.parametrize("poly, nv, pattern", [
    (_tri([[0.0, 0.0], [0.4, 0.0], [0.0, 0.4]]), 3, r"floe 1: the vertices must be about"),
    (_tri([[-0.2, -0.1], [0.0, 0.2], [0.2, -0.1]]), 3, "floe 1: the polygon must be counter"),
    (_tri([[-0.2, -0.1], [0.2, -0.1], [0.0, 0.2]]), 2, r"floe 1: n_vertices = 2, allowed \[3, 8\]"),
    (_tri([[-0.2, -0.1], [0.2, np.nan], [0.0, 0.2]]), 3, "floe 1: vertices must be finite"),
], ids=["not-about-centroid", "clockwise", "too-few-vertices", "not-finite"])
def test_bad_floe_polygons_name_the_floe(poly, nv, pattern):
    """The tank refuses a floe polygon that breaks the solver's contract (counter-clockwise,
    convex, about its centroid, 3 .. M finite vertices) before any kernel runs, naming the
    floe (index 1: the second of two; the first is a good square)."""
    f = hand_field([square(0.5), poly], [[2.0, -2.0], [4.0, -2.0]])
    f.n_vertices[1] = nv
    with pytest.raises(ValueError, match=pattern):
        IceTank(f, None, tank=TankParams(10.0, 5.0))


@pytest.mark.parametrize("value", ["two", "0", "-3"])
def test_bad_cpu_threads_variable_names_it(value):
    """``ICETANK_CPU_THREADS`` (the thread pool's size, which a Dask sweep sets for its
    workers) must be an integer >= 1; anything else is refused before Taichi starts, naming
    the variable. A fresh process: this one's Taichi is already initialised."""
    import os
    import subprocess
    import sys

    env = dict(os.environ, ICETANK_CPU_THREADS=value)
    r = subprocess.run([sys.executable, "-c", "import taichi_ice; taichi_ice.init('cpu')"],
                       env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode != 0
    assert f"ICETANK_CPU_THREADS={value!r}: must be an integer >= 1" in r.stderr


def _init_in_fresh_process(env: dict, fields: str) -> list[str]:
    """``taichi_ice.init('cpu')`` in a fresh Python with ``env`` (this process's Taichi is
    already initialised); the words it prints of ``fields``, an expression over ``c``
    (Taichi's configuration) and ``runtime`` (:mod:`taichi_ice.runtime`)."""
    import subprocess
    import sys

    code = ("import taichi as ti, taichi_ice; from taichi_ice import runtime; "
            f"taichi_ice.init('cpu'); c = ti.lang.impl.current_cfg(); print({fields})")
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    return r.stdout.split()[-(fields.count(",") + 1):]


@pytest.mark.parametrize("env_limit", [None, "12345678"])
def test_kernel_cache_limit_is_raised_unless_the_user_sets_one(env_limit, tmp_path):
    """Taichi's offline kernel cache drops a quarter of its files at every exit once it
    holds more than its limit (100 MiB by default), which this project's kernels reach, so
    :func:`taichi_ice.init` raises the limit to ``KERNEL_CACHE_BYTES``; a limit the user sets
    with ``TI_OFFLINE_CACHE_MAX_SIZE_OF_FILES`` wins. A fresh process each (this one's Taichi
    is already initialised), with its cache in a temporary folder: a small limit would
    otherwise clean the real cache at the process's exit."""
    import os

    from taichi_ice.runtime import KERNEL_CACHE_BYTES

    env = dict(os.environ, TI_OFFLINE_CACHE_FILE_PATH=str(tmp_path))
    env.pop("TI_OFFLINE_CACHE_MAX_SIZE_OF_FILES", None)
    if env_limit is not None:
        env["TI_OFFLINE_CACHE_MAX_SIZE_OF_FILES"] = env_limit
    size, policy, path = _init_in_fresh_process(
        env, "c.offline_cache_max_size_of_files, c.offline_cache_cleaning_policy, "
             "c.offline_cache_file_path")
    assert os.path.realpath(path.rstrip("/")) == os.path.realpath(tmp_path)
    want = KERNEL_CACHE_BYTES if env_limit is None else int(env_limit)
    assert int(size) == want
    assert KERNEL_CACHE_BYTES > 100 * 1024 * 1024  # above Taichi's default, or pointless
    assert policy == "lru"


def test_reinit_with_other_config_is_refused():
    with pytest.raises(RuntimeError, match="already initialised"):
        taichi_ice.init("cpu", "f32")


def test_divergence_raises_with_time():
    f = hand_field([square(0.5)], [[3.0, -2.5]])
    tank = IceTank(f, None, tank=TankParams(100.0, 5.0), solver=SolverParams(max_speed=5.0))
    tank.set_floe_velocity([[20.0, 0.0]])
    with pytest.raises(SolverDivergedError) as e:
        tank.advance(0.1)
    assert e.value.t == pytest.approx(0.1)
    tank.close()


def test_advance_needs_whole_steps_and_snapshot_shapes():
    f = hand_field([square(0.5), square(0.3)], [[3.0, -2.5], [5.0, -2.5]])
    tank = IceTank(f, None, tank=TankParams(10.0, 5.0))
    with pytest.raises(ValueError, match="whole number"):
        tank.advance(0.015)
    r = tank.advance(0.05)
    assert r.steps == 5 and r.t == pytest.approx(0.05) and r.n_floes == 2
    snap = tank.snapshot()
    assert snap["position_t"].shape == (2, 2) and snap["vertices_local"].shape == (2, 8, 2)
    assert np.array_equal(snap["n_vertices"], [4, 4])
    tank.close()


def test_small_tanks_share_field_shapes_and_keep_their_own():
    """Kernels compile once per set of fields, so tanks come in coarse shape buckets and a
    closed tank's fields are reused: a one-square hull-less tank (4-vertex polygons) and,
    after it, a generated field of 8-gons with the drillship hull get the very same fields
    (no second compilation). The padding stays inside: each snapshot has its field's own
    vertex count, and the breaking limit is still capacity_factor * N0 (in powers of two, at
    least 64), not the field capacity."""
    from taichi_ice.field import FloeSizeDistribution, generate_ice_field
    from taichi_ice.hull import drillship_hull

    a = IceTank(hand_field([square(0.5, n_pad=4)], [[3.0, -2.5]]), None,
                tank=TankParams(10.0, 5.0))
    assert a.snapshot()["vertices_local"].shape == (1, 4, 2)
    assert a.max_floes == 64
    r = a.advance(0.05)  # the padded 4-gon floats at rest in still water, exactly
    assert r.n_floes == 1 and np.array_equal(a.snapshot()["position_t"], [[3.0, -2.5]])
    fields = (a.m, a.s)
    a.close()
    f = generate_ice_field(14.0, 5.0, 0.6, 0.0287,
                           FloeSizeDistribution("uniform", 0.8, 0.05, 0.6, 1.0), 3)
    b = IceTank(f, drillship_hull(), tank=TankParams(14.0, 5.0),
                solver=SolverParams(capacity_factor=3.0))
    assert b.m is fields[0] and b.s is fields[1]
    assert b.snapshot()["vertices_local"].shape == (f.n_floes, f.vertices.shape[1], 2)
    assert b.max_floes == max(64, 1 << (int(np.ceil(3.0 * f.n_floes)) - 1).bit_length())
    b.close()


@pytest.mark.parametrize("value", ["turbo", "FULL", "0"])
def test_bad_kernel_opt_is_refused_naming_the_variable(value, monkeypatch):
    """``ICETANK_KERNEL_OPT`` and ``init``'s ``kernel_opt`` accept "fast" or "full" only; the
    error names the variable (or the argument) and the allowed values, before Taichi
    starts."""
    from taichi_ice import runtime

    monkeypatch.setenv("ICETANK_KERNEL_OPT", value)
    with pytest.raises(ValueError, match=f"ICETANK_KERNEL_OPT={value!r}: allowed 'fast' or "
                                         "'full'"):
        runtime._kernel_opt(None)
    with pytest.raises(ValueError, match=f"kernel_opt={value!r}: allowed 'fast' or 'full'"):
        runtime._kernel_opt(value)


def test_kernel_opt_precedence(monkeypatch):
    """The argument wins over the variable, the variable over the default; a blank variable
    counts as unset."""
    from taichi_ice import runtime

    monkeypatch.setenv("ICETANK_KERNEL_OPT", "fast")
    assert runtime._kernel_opt(None) == "fast"
    assert runtime._kernel_opt("full") == "full"
    monkeypatch.setenv("ICETANK_KERNEL_OPT", "  ")
    assert runtime._kernel_opt(None) == runtime.DEFAULT_KERNEL_OPT == "full"
    monkeypatch.delenv("ICETANK_KERNEL_OPT")
    assert runtime._kernel_opt(None) == "full"


@pytest.mark.parametrize("mode", ["fast", "full"])
def test_kernel_opt_reaches_taichi(mode, tmp_path):
    """The mode sets Taichi's ``advanced_optimization`` (and only that: the other settings
    the solver relies on, ``fast_math`` off among them, stay). A fresh process each."""
    import os

    env = dict(os.environ, ICETANK_KERNEL_OPT=mode, TI_OFFLINE_CACHE_FILE_PATH=str(tmp_path))
    got, adv, fm, cfgo = _init_in_fresh_process(
        env, "runtime.kernel_opt(), c.advanced_optimization, c.fast_math, c.cfg_optimization")
    assert got == mode
    assert adv == str(mode == "full")
    assert fm == "False"  # the bit-for-bit agreement of the two modes rests on this
    assert cfgo == "True"  # advanced_optimization alone gates the passes


def test_reinit_with_other_kernel_opt_is_refused():
    from taichi_ice import runtime

    other = "full" if runtime.kernel_opt() == "fast" else "fast"
    with pytest.raises(RuntimeError, match="kernel_opt="):
        taichi_ice.init("cpu", "f64", kernel_opt=other)


_SAME_RESULTS_SCRIPT = r"""
import sys
import numpy as np
import taichi_ice
from taichi_ice import runtime
from taichi_ice.bench import bench_scene
taichi_ice.init("cpu", "f64")
assert runtime.kernel_opt() == sys.argv[2]
tank = bench_scene(1500, pipeline=False)
n = tank.n_floes
rng = np.random.default_rng(3)
r = np.sqrt(tank.snapshot()["area"] / np.pi)
tank.set_floe_velocity(rng.normal(0.0, 0.3, (n, 2)), rng.normal(0.0, 1.0, n) * 0.3 / r)
res = tank.advance(0.3)
snap = tank.snapshot()
keys = ("position_t", "angle", "velocity_t", "omega", "heave", "roll", "pitch",
        "heave_rate", "tilt_rate")
np.savez(sys.argv[1], tau=res.tau_ice_b, pen=res.max_penetration,
         contacts=tank.s.cn.to_numpy()[:n], **{k: snap[k] for k in keys})
"""


@pytest.mark.slow
def test_fast_and_full_kernels_give_the_same_results(tmp_path):
    """``ICETANK_KERNEL_OPT=fast`` turns off Taichi's advanced IR passes (common
    subexpressions, store-to-load forwarding, dead stores). With ``fast_math`` off they only
    move or drop loads, stores and repeated arithmetic, so the results must be the same bit
    for bit: a 1 500-floe bench field stirred at 0.3 m/s (every floe moving, hundreds of
    contacts against each other and the hull), 30 steps of the one-thread step kernel, in
    one fresh process per mode. The full mode's kernels are the library's default; from an
    empty kernel cache they take about 5 minutes to compile on the 2-core machine, hence
    ``slow``."""
    import os
    import subprocess
    import sys

    script = tmp_path / "run.py"
    script.write_text(_SAME_RESULTS_SCRIPT)
    out = {}
    for mode in ("fast", "full"):
        path = tmp_path / f"{mode}.npz"
        env = dict(os.environ, ICETANK_KERNEL_OPT=mode)
        r = subprocess.run([sys.executable, str(script), str(path), mode], env=env,
                           capture_output=True, text=True, timeout=1500)
        assert r.returncode == 0, r.stderr[-2000:]
        out[mode] = dict(np.load(path))
    a, b = out["fast"], out["full"]
    assert a.keys() == b.keys()
    assert a["contacts"].sum() > 100  # a field in contact, not floes coasting apart
    assert np.abs(a["velocity_t"]).max() > 0.05
    for k in a:
        assert np.array_equal(a[k], b[k]), k
