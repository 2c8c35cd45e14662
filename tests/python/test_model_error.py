"""Model error through flatrate.sim (issue 11 part 1): the plant's vehicle differs from the
URDF, checked against closed forms; bad SPECs raise with the quantity named.

Run as `make pytest` does (FLATRATE_C_LIB, FLATRATE_BUILD_DIR set); skipped without the plant."""
import math
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "python"))

import flatrate  # noqa: E402
from flatrate import sim  # noqa: E402

FIREFLY = REPO / "examples" / "models" / "firefly.urdf"
QUAD = REPO / "examples" / "models" / "quadrotor_x.urdf"


needs_sim = pytest.mark.skipif(not sim.available(), reason="built without the plant (libflatrate_sim)")


@needs_sim
@pytest.mark.parametrize("urdf", [FIREFLY, QUAD])
def test_world_hover_speeds_follow_the_perturbed_mass_and_kn(urdf):
    """m g = N k_n n^2: 20 % more mass and 15 % less k_n raise the hover speed by sqrt(1.2 / 0.85);
    at the nominal hover speeds the perturbed vehicle sinks with g (0.85 / 1.2 - 1)."""
    nominal = sim.World(urdf, noise=False)
    wrong = sim.World(urdf, noise=False, model_error="mass=0.2,kn=-0.15")
    nominal.reset_hover([0, 0, 3])
    wrong.reset_hover([0, 0, 3])
    n0, n1 = nominal.truth().n, wrong.truth().n
    np.testing.assert_allclose(n1 / n0, math.sqrt(1.2 / 0.85), rtol=1e-12)
    r = wrong.step(n1)
    assert abs(r.a_W[2]) < 1e-6
    for _ in range(300):  # the speeds the autopilot believes hover (motors settle in 12 tau_down)
        r = wrong.step(n0)
    np.testing.assert_allclose(r.n, n0, rtol=1e-4)
    assert r.a_W[2] == pytest.approx(9.81 * (0.85 / 1.2 - 1.0), abs=2e-3)  # the plant sinks


@needs_sim
def test_bad_model_error_raises_with_the_quantity_named():
    for spec, words in (("mass=0.7", "mass = 0.7 is outside [-0.5, 0.5]"), ("random:2", "outside [0, 0.5]"),
                        ("drag=0.1", "unknown quantity 'drag'")):
        with pytest.raises(flatrate.FlatrateError) as e:
            sim.World(FIREFLY, model_error=spec)
        assert e.value.status == flatrate.INVALID_ARGUMENT and words in e.value.message
        with pytest.raises(flatrate.FlatrateError) as e:
            sim.fly("hover", urdf=FIREFLY, duration=0.1, settle_time=0.0, model_error=spec)
        assert words in e.value.message


@needs_sim
def test_fly_reports_the_model_error_it_flew():
    m = sim.fly("hover", urdf=FIREFLY, noise=False, duration=0.5, settle_time=0.0, model_error="mass=0.2,tau=0.3")
    assert m["model_error"]["mass"] == pytest.approx(0.2) and m["model_error"]["tau"] == pytest.approx(0.3)
    assert "model_error" not in sim.fly("hover", urdf=FIREFLY, noise=False, duration=0.5, settle_time=0.0)


@needs_sim
def test_callers_of_abi_0_1_pass_the_old_struct_sizes_and_get_no_model_error():
    """The options grew by one pointer (model_error); a caller built against the 0.1 header
    passes the old struct_size (160 / 96) and the library reads no byte beyond it."""
    import ctypes
    lib = sim.library()
    o = sim._WorldOptions()
    sim.check(lib.flatrate_sim_world_options_init(ctypes.byref(o)))
    assert o.struct_size == 168
    o.noise = 0
    o.model_error = b"mass=0.7"  # beyond the old size: must not be read
    o.struct_size = 160
    h = ctypes.c_void_p()
    assert lib.flatrate_sim_world_create(str(FIREFLY).encode(), ctypes.byref(o), ctypes.byref(h)) == 0
    assert lib.flatrate_sim_world_destroy(h) == 0
    o.struct_size = 164
    assert lib.flatrate_sim_world_create(str(FIREFLY).encode(), ctypes.byref(o), ctypes.byref(h)) == flatrate.INVALID_ARGUMENT
    assert b"accepts 160..168" in lib.flatrate_sim_last_error()
    c = sim._FlightConfig()
    sim.check(lib.flatrate_sim_flight_config_init(ctypes.byref(c)))
    assert c.struct_size == 184  # 96 + model_error, sensor_log_path, lumped_k, floor, floor_margin, vibration, fault_rotor + reserved2, fault_time
    c.urdf_path, c.scenario, c.model_error = str(FIREFLY).encode(), b"hover", b"mass=0.7"
    c.duration, c.settle_time, c.noise, c.struct_size = 0.1, 0.0, 0, 96
    m = sim._new(sim._Metrics)
    assert lib.flatrate_sim_fly(ctypes.byref(c), ctypes.byref(m)) == 0


@needs_sim
def test_fly_with_k_the_urdfs_own_k_changes_nothing_and_bad_k_raises(tmp_path):
    """flatrate.sim.fly(k=...) sets the autopilot's lumped parameters (eq 18). The URDF's own k
    (the FireFly's inertia is diagonal) flies the same flight as no k; a wrong one does not."""
    v = flatrate.Vehicle.from_urdf(FIREFLY)
    k = v.lumped_k
    base = sim.fly("hover", urdf=FIREFLY, noise=False, duration=2.0, settle_time=0.5, model_error="kn=-0.1")
    same = sim.fly("hover", urdf=FIREFLY, noise=False, duration=2.0, settle_time=0.5, model_error="kn=-0.1", k=k)
    assert same["rms_position_error"] == pytest.approx(base["rms_position_error"], rel=1e-6, abs=1e-9)
    p = tmp_path / "k.json"
    p.write_text('{"k": [%r, %r, %r, %r]}' % tuple(float(x) for x in k * [1, 1, 1, 0.9]))  # k_T 10 % low: the k_n error
    fixed = sim.fly("hover", urdf=FIREFLY, noise=False, duration=2.0, settle_time=0.5, model_error="kn=-0.1", k=str(p))
    assert fixed["max_z_error"] < 0.5 * base["max_z_error"]
    with pytest.raises(flatrate.FlatrateError) as e:
        sim.fly("hover", urdf=FIREFLY, duration=0.1, settle_time=0.0, k=[1e-5, -1e-5, 1e-6, 1e-6])
    assert "lumped_k" in e.value.message
    p.write_text('{"ekf": {"k_wx": 1e-5, "k_wy": null, "k_wz": 1e-6}, "ml": {"k_T": 7e-6}, "batch": {"k": [null, null, null, null]}}')
    with pytest.raises(ValueError):
        sim.read_k(p)


@needs_sim
def test_python_autopilot_takes_identified_k():
    """flatrate.Autopilot(lumped_k=...) (flatrate_autopilot_options.lumped_k, ABI 0.2): its
    allocation runs on the given k; a k_T 10 % low asks for 1/0.9 of the squared hover speeds."""
    v = flatrate.Vehicle.from_urdf(FIREFLY)
    k = v.lumped_k
    outs = []
    for kk in (None, k * [1, 1, 1, 0.9]):
        ap = flatrate.Autopilot(v) if kk is None else flatrate.Autopilot(v, lumped_k=kk)
        ap.initialize(0.0, [0, 0, 1], [1, 0, 0, 0])
        ap.hold([0, 0, 1], 0.0)
        for i in range(1, 30):
            t = 1e-3 * i
            ap.imu(t, [0, 0, 0], [0, 0, 9.81])
            out = ap.tick(t)
        outs.append(np.array(out.n))
    np.testing.assert_allclose(outs[1] ** 2 / outs[0] ** 2, 1 / 0.9, rtol=2e-3)
    with pytest.raises(flatrate.FlatrateError):
        flatrate.Autopilot(v, lumped_k=[1e-5, 0, 1e-6, 1e-6])
